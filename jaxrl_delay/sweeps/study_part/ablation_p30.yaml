# @package _global_
# Study part `ablation_p30`: ablation: filter threshold p = 30 %; the filtered learner alone,
# paired with the `methods` part's runs.
defaults:
  - /study_setup: ablation  # 10 seeds, 400 episodes, delays 0 and 5 s, no LQR rows
  - _self_
  - override /methods: filtered
  - override /experiment: paper_matched
name: ablation_p30  # the job's folder (hydra.sweep.subdir) and its results' name
target:
  filter_threshold: 0.30
