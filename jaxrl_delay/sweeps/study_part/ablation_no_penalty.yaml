# @package _global_
# Study part `ablation_no_penalty`: ablation: no force penalty, against the `methods` part.
defaults:
  - /study_setup: ablation  # 10 seeds, 400 episodes, delays 0 and 5 s, no LQR rows
  - _self_
  - override /experiment: paper_matched
name: ablation_no_penalty  # the job's folder (hydra.sweep.subdir) and its results' name
env:
  force_penalty: 0.0
