# @package _global_
# Study part `ablation_unscaled`: ablation: target weights not divided by their sum (the paper's
# literal target); the filtered learner alone, paired with the `methods` part's runs.
defaults:
  - _self_
  - override /experiment: paper_matched
name: ablation_unscaled  # the job's folder (hydra.sweep.subdir) and its results' name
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
  scaling: none
