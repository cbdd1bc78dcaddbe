# @package _global_
# The continuous delay curve, held out: trained on a fresh synthetic motion every episode, scored on
# three real records never used in training or selection. Same delays, learners, networks and seeds
# as experiment=continuous_curve.
defaults:
  - continuous_curve
  - /held_out: trained_on_synthetic  # eval.records: conf/held_out/trained_on_synthetic.yaml
  - override /ground_motion: synthetic
  - _self_
name: continuous_curve_held_out
