# @package _global_
# Study part `synthetic_training`: trained on a fresh synthetic motion every episode, scored on
# real records (experiment=generalisation: conf/held_out/trained_on_synthetic.yaml).
defaults:
  - _self_
  - override /experiment: generalisation
name: synthetic_training  # the job's folder (hydra.sweep.subdir) and its results' name
grid:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  delays: [0.0, 5.0]
train:
  episodes: 400
agent:
  methods: [one_step, filtered]
