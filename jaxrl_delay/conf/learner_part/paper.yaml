# @package _global_
# Learner `paper`: one-step and filtered DQN side by side.
defaults:
  - override /methods: paper
  - _self_
agent: {name: paper}  # the results' agent label, the job's folder
