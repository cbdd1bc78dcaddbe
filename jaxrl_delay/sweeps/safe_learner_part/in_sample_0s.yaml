# @package _global_
# Safe-learner job `in_sample_0s`: agent=safe in-sample at 0 s: trained and scored on Lucerne 260.
defaults:
  - /study_setup: job  # 10 seeds, 400 episodes
  - _self_
  - override /experiment: delay_curve
  - override /methods: one_step
  - override /abstain: validated
name: in_sample_0s  # the job's folder (hydra.sweep.subdir) and its results' name
grid: {delays: [0.0]}
observe: predicted
