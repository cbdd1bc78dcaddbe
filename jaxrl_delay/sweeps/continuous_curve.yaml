# The continuous delay curve: SAC and TD3, plain and predicted-state, in-sample and held out, and the
# abstaining predicted-state TD3 and SAC and the residual SAC (its action corrects the tuned LQR),
# greedy and abstaining, held out, each at 11 delays from 0 to 10 s (5 seeds, 30 episodes, 2 x 64 networks).
# One multirun, one job per file in sweeps/continuous_curve_part/ (each sets its keys, its config groups and its name):
#   python -m jaxrl_delay -m --config-name continuous_curve
# Each job writes multirun/continuous_curve/<name>/ (a job whose folder holds results.json is read, not rerun);
# when the multirun ends, the callback renders multirun/continuous_curve/continuous_curve.md from every
# finished job, beside the DQN delay curve of multirun/delay_curve/ where it exists.
# Some jobs only: +continuous_curve_part=<job>,<job>; on a SLURM cluster: hydra/launcher=submitit_slurm
# hydra.launcher.partition=<p> (sweeps/README.md).
defaults:
  - config
  - override hydra/launcher: one_at_a_time  # sweeps/hydra/launcher/: joblib, n_jobs=1
  - _self_
hydra:
  sweep:
    dir: multirun/continuous_curve
    subdir: ${name}  # each job's name: its folder
  sweeper:
    params:
      +continuous_curve_part: held_out_sac,held_out_sac_predicted,held_out_td3,held_out_td3_predicted,held_out_abstaining,held_out_abstaining_sac,held_out_sac_residual,held_out_abstaining_sac_residual,in_sample_sac,in_sample_sac_predicted,in_sample_td3,in_sample_td3_predicted
  callbacks:
    report:
      _target_: jaxrl_delay.analysis.continuous_curve.Report
