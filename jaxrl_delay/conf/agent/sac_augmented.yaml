# SAC on the augmented state: the observation plus the actions in flight (scaled to [-1, 1]), the
# standard delay-aware baseline for continuous control.
defaults:
  - sac
  - _self_
name: sac_augmented
observe: pending
