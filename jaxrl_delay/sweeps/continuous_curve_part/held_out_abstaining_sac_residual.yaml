# @package _global_
# Continuous-curve job `held_out_abstaining_sac_residual`: the abstaining residual SAC held out
# (agent=sac_residual_safe: where it abstains, the tuned LQR acts alone), at 11 delays.
defaults:
  - _self_
  - override /experiment: continuous_curve_held_out
  - override /abstain: validated
name: held_out_abstaining_sac_residual  # the job's folder (hydra.sweep.subdir) and its results' name
eval:
  bounds: false  # the tuned LQR and clairvoyant rows are the plain SAC job's (the same structure, records and delays)
observe: predicted
residual: lqr_tuned
