# @package _global_
# Learner `sac`: SAC on the delayed observation.
defaults:
  - override /agent: sac
  - override /methods: one_step
  - _self_
agent: {name: sac}  # the results' agent label, the job's folder
