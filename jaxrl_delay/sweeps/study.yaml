# The study: every controller on the paper's record, the held-out records and the ablations (10
# seeds, 400 episodes). Its delay-curve and safe-learner parts are the jobs of sweeps/delay_curve.yaml
# and sweeps/safe_learner.yaml, which the report reads from multirun/delay_curve/ and
# multirun/safe_learner/ (run them too).
# One multirun, one job per file in sweeps/study_part/ (each sets its keys, its config groups and its name):
#   python -m jaxrl_delay -m --config-name study
# Each job writes multirun/study/<name>/ (a job whose folder holds results.json is read, not rerun);
# when the multirun ends, the callback renders multirun/study/study.md from every finished job.
# Some jobs only: +study_part=<job>,<job>; on a SLURM cluster: hydra/launcher=submitit_slurm
# hydra.launcher.partition=<p> (sweeps/README.md).
defaults:
  - config
  - override hydra/launcher: one_at_a_time  # sweeps/hydra/launcher/: joblib, n_jobs=1
  - _self_
hydra:
  sweep:
    dir: multirun/study
    subdir: ${name}  # each job's name: its folder
  sweeper:
    params:
      +study_part: methods,paper_structure,synthetic_training,delay_aware,delay_predicted,ablation_sync20,ablation_penalty_per_N,ablation_no_penalty,ablation_unscaled,ablation_p05,ablation_p30,ablation_geometric_bootstrap
  callbacks:
    report:
      _target_: jaxrl_delay.analysis.study.Report
