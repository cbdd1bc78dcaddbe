# Study part `synthetic_training`: trained on a fresh synthetic motion every episode, scored on
# real records (experiment=generalisation: conf/held_out/trained_on_synthetic.yaml).
# One job, into multirun/study/synthetic_training/:
#   python -m jaxrl_delay -m --config-dir sweeps --config-name study_synthetic_training
# Every job of the study, here or on a SLURM cluster: sweeps/_study.yaml.
defaults:
  - _study
  - _self_
name: synthetic_training  # the job's folder (hydra.sweep.subdir) and its results' name
hydra:
  sweeper:
    # The job's overrides (written to its .hydra/overrides.yaml; the report shows them).
    params:
      experiment: generalisation
      grid.seeds: "[0,1,2,3,4,5,6,7,8,9]"
      train.episodes: "400"
      grid.delays: "[0.0,5.0]"
      agent.methods: "[one_step,filtered]"
