# @package _global_
# Learner `td3_abstaining`: TD3 that abstains after training where it cannot help (abstain=validated, five margins).
defaults:
  - override /agent: td3
  - override /methods: one_step
  - override /abstain: validated
  - _self_
agent: {name: td3_abstaining}  # the results' agent label, the job's folder
abstain: {margins: [0.0, 0.0001, 0.001, 0.01, 0.1]}
