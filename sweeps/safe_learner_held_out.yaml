# Safe-learner job `held_out`: agent=safe held out at the delay curve's 11 delays, with the delay-
# shifted target beside the one-step one (a lever).
# One job, into multirun/safe_learner/held_out/:
#   python -m jaxrl_delay -m --config-dir sweeps --config-name safe_learner_held_out
# Every job of the study, here or on a SLURM cluster: sweeps/_safe_learner.yaml.
defaults:
  - _safe_learner
  - _self_
name: held_out  # the job's folder (hydra.sweep.subdir) and its results' name
hydra:
  sweeper:
    # The job's overrides (written to its .hydra/overrides.yaml; the report shows them).
    params:
      experiment: delay_curve_held_out
      agent: safe
      agent.methods: "[one_step,delay_shifted]"
      grid.seeds: "[0,1,2,3,4,5,6,7,8,9]"
      train.episodes: "400"
