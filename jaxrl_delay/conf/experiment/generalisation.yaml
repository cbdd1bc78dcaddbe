# @package _global_
# Train on a fresh synthetic motion every episode; score on real records never seen in training.
defaults:
  - /held_out: trained_on_synthetic  # eval.records: conf/held_out/trained_on_synthetic.yaml
  - override /ground_motion: synthetic
name: generalisation
# A fresh synthetic motion every episode, drawn inside the training program from the run's key.
eval:
  every_slots: 10
