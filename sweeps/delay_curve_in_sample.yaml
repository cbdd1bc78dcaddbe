# Delay-curve job `in_sample`: in-sample: paper_matched trained and scored on Lucerne 260, one-
# step, delay-shifted and filtered DQN at 11 delays from 0 to 10 s.
# One job, into multirun/delay_curve/in_sample/:
#   python -m jaxrl_delay -m --config-dir sweeps --config-name delay_curve_in_sample
# Every job of the study, here or on a SLURM cluster: sweeps/_delay_curve.yaml.
defaults:
  - _delay_curve
  - _self_
name: in_sample  # the job's folder (hydra.sweep.subdir) and its results' name
hydra:
  sweeper:
    # The job's overrides (written to its .hydra/overrides.yaml; the report shows them).
    params:
      experiment: delay_curve
      grid.seeds: "[0,1,2,3,4]"
      train.episodes: "400"
