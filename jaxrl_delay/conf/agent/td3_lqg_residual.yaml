# TD3 whose action corrects the LQG sample controller on the building's sensors (env=building):
# residual policy learning (Silver et al., 2018; Johannink et al., 2019). A zero correction is the
# LQG of the results' lqg row, designed for the run's delay.
defaults:
  - td3
  - _self_
name: td3_lqg_residual
residual_on: lqg
