# @package _global_
# Learner `sac_augmented`: SAC on the augmented state (the observation and the actions in flight).
defaults:
  - override /agent: sac
  - override /methods: one_step
  - _self_
agent: {name: sac_augmented}  # the results' agent label, the job's folder
observe: pending
