# @package _global_
# What every job of the study shares (sweeps/study_part/, sweeps/safe_learner_part/): 10 seeds, 400 episodes.
grid:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
train:
  slots: 400
