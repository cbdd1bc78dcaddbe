# @package _global_
# Study part `ablation_penalty_per_N`: ablation: the paper's literal force penalty, 0.005 per N,
# against the `methods` part.
defaults:
  - _self_
  - override /experiment: paper_matched
name: ablation_penalty_per_N  # the job's folder (hydra.sweep.subdir) and its results' name
grid:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  delays: [0.0, 5.0]
train:
  episodes: 400
agent:
  methods: [one_step, filtered]
eval:
  lqr: false
env:
  force_unit: "N"
