# @package _global_
# Learner `shifted`: one-step and delay-shifted n-step DQN side by side.
defaults:
  - override /methods: shifted
  - _self_
agent: {name: shifted}  # the results' agent label, the job's folder
