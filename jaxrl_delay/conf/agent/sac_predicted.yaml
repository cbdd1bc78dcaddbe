# SAC that also observes the Smith predictor's state (where the forces in flight take the structure
# when its own command first acts): the predicted-state baseline for continuous structural control.
defaults:
  - sac
  - _self_
name: sac_predicted
observe: predicted
