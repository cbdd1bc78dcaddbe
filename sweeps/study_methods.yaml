# Study part `methods`: every learner that shares one program (one-step, n-step, delay-shifted and
# filtered DQN) on paper_matched, trained and scored on Lucerne 260, and scored on the held-out
# records of conf/held_out/trained_on_lucerne260.yaml.
# One job, into multirun/study/methods/:
#   python -m jaxrl_delay -m --config-dir sweeps --config-name study_methods
# Every job of the study, here or on a SLURM cluster: sweeps/_study.yaml.
defaults:
  - _study
  - _self_
name: methods  # the job's folder (hydra.sweep.subdir) and its results' name
hydra:
  sweeper:
    # The job's overrides (written to its .hydra/overrides.yaml; the report shows them).
    params:
      experiment: paper_matched
      grid.seeds: "[0,1,2,3,4,5,6,7,8,9]"
      train.episodes: "400"
      agent.methods: "[one_step,n_step,delay_shifted,filtered]"
      +held_out: trained_on_lucerne260
