# @package _global_
# Continuous-curve job `in_sample_sac`: agent=sac, in-sample: trained and scored on Lucerne 260, at 11 delays.
defaults:
  - _self_
  - override /experiment: continuous_curve
name: in_sample_sac  # the job's folder (hydra.sweep.subdir) and its results' name
eval:
  bounds: true  # the tuned LQR (levels and continuous) and the clairvoyant bound, written once per protocol, here
