# Every job of the delay curve (sweeps/delay_curve_*.yaml) shares these settings.
# Not a sweep of its own. Each config that includes it is one job (Hydra's basic sweeper runs the
# product of its axes, and these jobs differ in several keys at once): it writes multirun/delay_curve/<name>/,
# the folder `python -m jaxrl_delay.analysis.delay_curve` reads, and when its multirun ends the
# callback below renders multirun/delay_curve/delay_curve.md from every finished job (nothing is run for it).
# A job whose folder already holds results.json is not recomputed.
#
# Every job on this machine (the joblib launcher; one job per config, so one at a time, as one job
# already uses both cores):
#   for c in sweeps/delay_curve_*.yaml; do python -m jaxrl_delay -m --config-dir sweeps --config-name $(basename $c .yaml); done
# The same on a SLURM cluster (pip install -e .[launchers]; every job submitted at once):
#   for c in sweeps/delay_curve_*.yaml; do python -m jaxrl_delay -m --config-dir sweeps --config-name $(basename $c .yaml) \
#     hydra/launcher=submitit_slurm hydra.launcher.partition=<partition> hydra.launcher.timeout_min=720 & done; wait
# hydra.launcher.n_jobs is not set here: with one job per multirun it changes nothing, and a value in
# this file would make hydra/launcher=submitit_slurm refuse the config (Key 'n_jobs' not in 'SlurmQueueConf').
defaults:
  - config
  - override hydra/launcher: joblib
  - _self_
hydra:
  sweep:
    dir: multirun/delay_curve
    subdir: ${name}  # each config's name: its job's folder
  callbacks:
    report:
      _target_: jaxrl_delay.analysis.delay_curve.Report
