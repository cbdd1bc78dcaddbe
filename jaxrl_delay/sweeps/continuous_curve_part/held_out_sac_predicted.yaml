# @package _global_
# Continuous-curve job `held_out_sac_predicted`: agent=sac_predicted, held out: trained on synthetic motions, scored on three real records, at 11 delays.
defaults:
  - _self_
  - override /experiment: continuous_curve_held_out
name: held_out_sac_predicted  # the job's folder (hydra.sweep.subdir) and its results' name
eval:
  bounds: false  # the tuned LQR and clairvoyant rows are the plain SAC job's (the same structure, records and delays)
observe: predicted
