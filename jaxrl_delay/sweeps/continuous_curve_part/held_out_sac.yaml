# @package _global_
# Continuous-curve job `held_out_sac`: agent=sac, held out: trained on synthetic motions, scored on three real records, at 11 delays.
defaults:
  - _self_
  - override /experiment: continuous_curve_held_out
name: held_out_sac  # the job's folder (hydra.sweep.subdir) and its results' name
eval:
  bounds: true  # the tuned LQR (levels and continuous) and the clairvoyant bound, written once per protocol, here
