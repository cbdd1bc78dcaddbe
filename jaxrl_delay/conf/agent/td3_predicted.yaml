# TD3 that also observes the Smith predictor's state (where the forces in flight take the structure
# when its own command first acts): the predicted-state baseline for continuous structural control.
defaults:
  - td3
  - _self_
name: td3_predicted
observe: predicted
