# @package _global_
# Delay-curve job `in_sample_predicted`: in-sample, the predicted-state learner (its own program:
# two more inputs).
defaults:
  - _self_
  - override /experiment: delay_curve
  - override /methods: one_step
name: in_sample_predicted  # the job's folder (hydra.sweep.subdir) and its results' name
observe: predicted
