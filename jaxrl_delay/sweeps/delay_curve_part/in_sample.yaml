# @package _global_
# Delay-curve job `in_sample`: in-sample: paper_matched trained and scored on Lucerne 260, one-
# step, delay-shifted and filtered DQN at 11 delays from 0 to 10 s.
defaults:
  - _self_
  - override /experiment: delay_curve
name: in_sample  # the job's folder (hydra.sweep.subdir) and its results' name
