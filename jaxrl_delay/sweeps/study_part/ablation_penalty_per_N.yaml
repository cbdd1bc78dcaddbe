# @package _global_
# Study part `ablation_penalty_per_N`: ablation: the paper's literal force penalty, 0.005 per N,
# against the `methods` part.
defaults:
  - /study_setup: ablation  # 10 seeds, 400 episodes, delays 0 and 5 s, no LQR rows
  - _self_
  - override /experiment: paper_matched
name: ablation_penalty_per_N  # the job's folder (hydra.sweep.subdir) and its results' name
env:
  force_unit: "N"
