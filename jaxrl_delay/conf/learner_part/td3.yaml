# @package _global_
# Learner `td3`: TD3 on the env's sensors.
defaults:
  - override /agent: td3
  - override /methods: one_step
  - _self_
agent: {name: td3}  # the results' agent label, the job's folder
