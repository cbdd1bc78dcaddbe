# Delay-curve job `in_sample_predicted`: in-sample, the predicted-state learner (its own program:
# two more inputs).
# One job, into multirun/delay_curve/in_sample_predicted/:
#   python -m jaxrl_delay -m --config-dir sweeps --config-name delay_curve_in_sample_predicted
# Every job of the study, here or on a SLURM cluster: sweeps/_delay_curve.yaml.
defaults:
  - _delay_curve
  - _self_
name: in_sample_predicted  # the job's folder (hydra.sweep.subdir) and its results' name
hydra:
  sweeper:
    # The job's overrides (written to its .hydra/overrides.yaml; the report shows them).
    params:
      experiment: delay_curve
      agent: delay_predicted
      grid.seeds: "[0,1,2,3,4]"
      train.episodes: "400"
