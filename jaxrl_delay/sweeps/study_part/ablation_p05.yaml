# @package _global_
# Study part `ablation_p05`: ablation: filter threshold p = 5 %; the filtered learner alone,
# paired with the `methods` part's runs.
defaults:
  - _self_
  - override /experiment: paper_matched
name: ablation_p05  # the job's folder (hydra.sweep.subdir) and its results' name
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
  filter_threshold: 0.05
