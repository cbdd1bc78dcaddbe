# @package _global_
# The delay curve, held out: trained on a fresh synthetic motion every episode, scored on three real
# records never used in training or selection. Same delays, methods and seeds as experiment=delay_curve.
defaults:
  - /held_out: trained_on_synthetic  # eval.records: conf/held_out/trained_on_synthetic.yaml
  - override /agent: delay_curve  # agent=X on the command line still wins
  - override /structure: paper_matched
  - override /ground_motion: synthetic
name: delay_curve_held_out
protocol: held_out
grid:
  seeds: [0, 1, 2, 3, 4]
  delays: [0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]
train: {episodes: 400}
eval:
  lqr: false
