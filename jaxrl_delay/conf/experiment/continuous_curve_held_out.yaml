# @package _global_
# The continuous delay curve, held out: trained on a fresh synthetic motion every episode, scored on
# three real records never used in training or selection. Same delays, learners, networks and seeds
# as experiment=continuous_curve.
defaults:
  - /held_out: trained_on_synthetic  # eval.records: conf/held_out/trained_on_synthetic.yaml
  - override /agent: sac
  - override /structure: paper_matched
  - override /ground_motion: synthetic
name: continuous_curve_held_out
protocol: held_out
env: {action: continuous}
agent:
  hidden: [64, 64]
  batch_size: 64
  train_every: 4
  buffer_transitions: 60000
grid:
  seeds: [0, 1, 2, 3, 4]
  delays: [0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]
train: {episodes: 30}
eval: {lqr: false, chance_level: false}
