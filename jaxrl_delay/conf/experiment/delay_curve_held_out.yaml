# @package _global_
# The delay curve, held out: trained on a fresh synthetic motion every episode, scored on three real
# records never used in training or selection. Same delays, methods and seeds as experiment=delay_curve.
defaults:
  - delay_curve
  - /held_out: trained_on_synthetic  # eval.records: conf/held_out/trained_on_synthetic.yaml
  - override /ground_motion: synthetic
  - _self_
name: delay_curve_held_out
