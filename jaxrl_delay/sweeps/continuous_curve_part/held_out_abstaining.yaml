# @package _global_
# Continuous-curve job `held_out_abstaining`: the abstaining
# predicted-state TD3 held out (agent=td3_safe), at 11 delays (held_out_abstaining_sac: SAC).
defaults:
  - _self_
  - override /experiment: continuous_curve_held_out
  - override /agent: td3
  - override /abstain: validated
name: held_out_abstaining  # the job's folder (hydra.sweep.subdir) and its results' name
eval:
  bounds: false  # the tuned LQR and clairvoyant rows are the plain SAC job's (the same structure, records and delays)
observe: predicted
