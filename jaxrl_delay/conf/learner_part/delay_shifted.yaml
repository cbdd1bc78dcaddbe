# @package _global_
# Learner `delay_shifted`: the delay-shifted n-step DQN.
defaults:
  - override /methods: delay_shifted
  - _self_
agent: {name: delay_shifted}  # the results' agent label, the job's folder
