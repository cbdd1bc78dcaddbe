# Delay-curve job `held_out`: held out: trained on a fresh synthetic motion every episode, scored
# on the records of conf/held_out/trained_on_synthetic.yaml, at the same 11 delays.
# One job, into multirun/delay_curve/held_out/:
#   python -m jaxrl_delay -m --config-dir sweeps --config-name delay_curve_held_out
# Every job of the study, here or on a SLURM cluster: sweeps/_delay_curve.yaml.
defaults:
  - _delay_curve
  - _self_
name: held_out  # the job's folder (hydra.sweep.subdir) and its results' name
hydra:
  sweeper:
    # The job's overrides (written to its .hydra/overrides.yaml; the report shows them).
    params:
      experiment: delay_curve_held_out
      grid.seeds: "[0,1,2,3,4]"
      train.episodes: "400"
