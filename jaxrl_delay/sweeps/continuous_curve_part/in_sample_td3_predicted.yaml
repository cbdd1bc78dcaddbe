# @package _global_
# Continuous-curve job `in_sample_td3_predicted`: agent=td3_predicted, in-sample: trained and scored on Lucerne 260, at 11 delays.
defaults:
  - _self_
  - override /experiment: continuous_curve
  - override /agent: td3
name: in_sample_td3_predicted  # the job's folder (hydra.sweep.subdir) and its results' name
eval:
  bounds: false  # the tuned LQR and clairvoyant rows are the plain SAC job's (the same structure, records and delays)
observe: predicted
