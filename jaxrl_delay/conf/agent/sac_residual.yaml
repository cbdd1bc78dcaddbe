# Residual SAC: the predicted-state SAC whose action is a correction added to the tuned LQR's law
# (the LQR on the exact predictor's state, its force price tuned per delay on the training record, a
# continuous force clipped to the cap): residual policy learning (Silver et al., 2018; Johannink et
# al., 2019). Zero action is that LQR, so the learner starts from it and learns what it misses.
defaults:
  - sac_predicted
  - _self_
name: sac_residual
residual_on: lqr_tuned
