# @package _global_
# Study part `ablation_geometric_bootstrap`: ablation: gamma_(n+1) = 0.99^(n+1) instead of the
# filter value after the cut; the filtered learner alone, paired with the `methods` part's runs.
defaults:
  - _self_
  - override /experiment: paper_matched
name: ablation_geometric_bootstrap  # the job's folder (hydra.sweep.subdir) and its results' name
grid:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  delays: [0.0, 5.0]
train:
  episodes: 400
agent:
  methods: [filtered]
eval:
  lqr: false
target:
  filter_bootstrap: geometric
