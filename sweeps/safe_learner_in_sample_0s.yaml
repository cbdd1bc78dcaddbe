# Safe-learner job `in_sample_0s`: agent=safe in-sample at 0 s: trained and scored on Lucerne 260.
# One job, into multirun/safe_learner/in_sample_0s/:
#   python -m jaxrl_delay -m --config-dir sweeps --config-name safe_learner_in_sample_0s
# Every job of the study, here or on a SLURM cluster: sweeps/_safe_learner.yaml.
defaults:
  - _safe_learner
  - _self_
name: in_sample_0s  # the job's folder (hydra.sweep.subdir) and its results' name
hydra:
  sweeper:
    # The job's overrides (written to its .hydra/overrides.yaml; the report shows them).
    params:
      experiment: delay_curve
      agent: safe
      grid.delays: "[0.0]"
      grid.seeds: "[0,1,2,3,4,5,6,7,8,9]"
      train.episodes: "400"
