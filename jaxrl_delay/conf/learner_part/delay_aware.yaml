# @package _global_
# Learner `delay_aware`: one-step DQN that also observes the commands in flight.
defaults:
  - override /methods: one_step
  - _self_
agent: {name: delay_aware}  # the results' agent label, the job's folder
observe: pending
