# @package _global_
# Delay-curve job `held_out_predicted`: held out, the predicted-state learner.
defaults:
  - _self_
  - override /experiment: delay_curve_held_out
  - override /methods: one_step
name: held_out_predicted  # the job's folder (hydra.sweep.subdir) and its results' name
observe: predicted
