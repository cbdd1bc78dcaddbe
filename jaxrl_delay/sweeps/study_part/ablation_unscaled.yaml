# @package _global_
# Study part `ablation_unscaled`: ablation: target weights not divided by their sum (the paper's
# literal target); the filtered learner alone, paired with the `methods` part's runs.
defaults:
  - /study_setup: ablation  # 10 seeds, 400 episodes, delays 0 and 5 s, no LQR rows
  - _self_
  - override /methods: filtered
  - override /experiment: paper_matched
name: ablation_unscaled  # the job's folder (hydra.sweep.subdir) and its results' name
target:
  scaling: none
