# Study part `delay_aware`: one-step DQN that observes the forces in flight (500 more inputs at 5
# s), against the `methods` part's one-step runs.
# One job, into multirun/study/delay_aware/:
#   python -m jaxrl_delay -m --config-dir sweeps --config-name study_delay_aware
# Every job of the study, here or on a SLURM cluster: sweeps/_study.yaml.
defaults:
  - _study
  - _self_
name: delay_aware  # the job's folder (hydra.sweep.subdir) and its results' name
hydra:
  sweeper:
    # The job's overrides (written to its .hydra/overrides.yaml; the report shows them).
    params:
      experiment: paper_matched
      grid.seeds: "[0,1,2,3,4,5,6,7,8,9]"
      train.episodes: "400"
      agent: delay_aware
      grid.delays: "[5.0]"
      +held_out: trained_on_lucerne260
      eval.lqr: "false"
