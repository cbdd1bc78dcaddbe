# SAC whose action corrects the LQG sample controller on the building's sensors (env=building):
# residual policy learning (Silver et al., 2018; Johannink et al., 2019). A zero correction is the
# LQG of the results' lqg row, designed for the run's delay.
defaults:
  - sac
  - _self_
name: sac_lqg_residual
residual_on: lqg
