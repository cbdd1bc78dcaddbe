# The delay curve: four jobs, each at 11 delays from 0 to 10 s (5 seeds, 400 episodes).
# One multirun, one job per file in sweeps/delay_curve_part/ (each sets its keys, its config groups and its name):
#   python -m jaxrl_delay -m --config-name delay_curve
# Each job writes multirun/delay_curve/<name>/ (a job whose folder holds results.json is read, not rerun);
# when the multirun ends, the callback renders multirun/delay_curve/delay_curve.md from every finished job.
# Some jobs only: +delay_curve_part=<job>,<job>; on a SLURM cluster: hydra/launcher=submitit_slurm
# hydra.launcher.partition=<p> (sweeps/README.md).
defaults:
  - config
  - override hydra/launcher: one_at_a_time  # sweeps/hydra/launcher/: joblib, n_jobs=1
  - _self_
hydra:
  sweep:
    dir: multirun/delay_curve
    subdir: ${name}  # each job's name: its folder
  sweeper:
    params:
      +delay_curve_part: in_sample,in_sample_predicted,held_out,held_out_predicted
  callbacks:
    report:
      _target_: jaxrl_delay.analysis.delay_curve.Report
