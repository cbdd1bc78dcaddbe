# The safe learner (agent=safe): held out along the delay curve and in-sample at 0 s (10 seeds,
# 400 episodes). Its state lever reads the delay curve's held_out job (multirun/delay_curve/held_out).
# One multirun, one job per file in sweeps/safe_learner_part/ (each sets its keys, its config groups and its name):
#   python -m jaxrl_delay -m --config-name safe_learner
# Each job writes multirun/safe_learner/<name>/ (a job whose folder holds results.json is read, not rerun);
# when the multirun ends, the callback renders multirun/safe_learner/safe_learner.md from every finished job.
# Some jobs only: +safe_learner_part=<job>,<job>; on a SLURM cluster: hydra/launcher=submitit_slurm
# hydra.launcher.partition=<p> (sweeps/README.md).
defaults:
  - config
  - override hydra/launcher: one_at_a_time  # sweeps/hydra/launcher/: joblib, n_jobs=1
  - _self_
hydra:
  sweep:
    dir: multirun/safe_learner
    subdir: ${name}  # each job's name: its folder
  sweeper:
    params:
      +safe_learner_part: held_out,in_sample_0s
  callbacks:
    report:
      _target_: jaxrl_delay.analysis.safe_learner.Report
