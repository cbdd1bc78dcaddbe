# @package _global_
# Safe-learner job `in_sample_0s`: agent=safe in-sample at 0 s: trained and scored on Lucerne 260.
defaults:
  - _self_
  - override /experiment: delay_curve
  - override /agent: safe
name: in_sample_0s  # the job's folder (hydra.sweep.subdir) and its results' name
grid:
  delays: [0.0]
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
train:
  episodes: 400
