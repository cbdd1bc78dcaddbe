# @package _global_
# Study part `paper_structure`: the structure exactly as the paper states it (T = 0.1 s, damping
# ratio 0.994), delay 0.
defaults:
  - _self_
  - override /experiment: paper
name: paper_structure  # the job's folder (hydra.sweep.subdir) and its results' name
grid:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  delays: [0.0]
train:
  episodes: 400
agent:
  methods: [one_step, filtered]
