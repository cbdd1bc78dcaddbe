# @package _global_
# Study part `ablation_geometric_bootstrap`: ablation: gamma_(n+1) = 0.99^(n+1) instead of the
# filter value after the cut; the filtered learner alone, paired with the `methods` part's runs.
defaults:
  - /study_setup: ablation  # 10 seeds, 400 episodes, delays 0 and 5 s, no LQR rows
  - _self_
  - override /methods: filtered
  - override /experiment: paper_matched
name: ablation_geometric_bootstrap  # the job's folder (hydra.sweep.subdir) and its results' name
target:
  filter_bootstrap: geometric
