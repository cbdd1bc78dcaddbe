# @package _global_
# Safe-learner job `held_out`: agent=safe held out at the delay curve's 11 delays, with the delay-
# shifted target beside the one-step one (a lever).
defaults:
  - _self_
  - override /experiment: delay_curve_held_out
  - override /agent: safe
name: held_out  # the job's folder (hydra.sweep.subdir) and its results' name
agent:
  methods: [one_step, delay_shifted]
grid:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
train:
  episodes: 400
