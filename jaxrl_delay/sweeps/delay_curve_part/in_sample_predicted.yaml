# @package _global_
# Delay-curve job `in_sample_predicted`: in-sample, the predicted-state learner (its own program:
# two more inputs).
defaults:
  - _self_
  - override /experiment: delay_curve
  - override /agent: delay_predicted
name: in_sample_predicted  # the job's folder (hydra.sweep.subdir) and its results' name
grid:
  seeds: [0, 1, 2, 3, 4]
train:
  episodes: 400
