# @package _global_
# Learner `bpql`: BPQL: its critic on the delay-free state, its actor on the augmented state.
defaults:
  - override /agent: bpql
  - override /methods: delay_shifted
  - _self_
agent: {name: bpql}  # the results' agent label, the job's folder
observe: pending
