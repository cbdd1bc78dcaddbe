# @package _global_
# Continuous-curve job `in_sample_sac_predicted`: agent=sac_predicted, in-sample: trained and scored on Lucerne 260, at 11 delays.
defaults:
  - _self_
  - override /experiment: continuous_curve
name: in_sample_sac_predicted  # the job's folder (hydra.sweep.subdir) and its results' name
eval:
  bounds: false  # the tuned LQR and clairvoyant rows are the plain SAC job's (the same structure, records and delays)
observe: predicted
