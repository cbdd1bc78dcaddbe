# @package _global_
# Learner `delay_aware_wide`: the delay-aware DQN with a network sized for its inputs: 120-84
# (at 20 steps of delay Acrobot's augmented state has 66 entries).
defaults:
  - override /methods: one_step
  - _self_
agent: {name: delay_aware_wide, hidden: [120, 84]}  # the results' agent label, the job's folder
observe: pending
