# The abstaining residual SAC: agent=sac_residual, and after training it adds its correction only
# where its critic's advantage over the zero correction (the tuned LQR alone) exceeds
# margin * |Q(zero correction)|; elsewhere the LQR acts alone. The margin, or "never correct", is
# chosen per run on synthetic validation motions, never on a scored record (the `calibrated` column).
defaults:
  - sac_residual
  - _self_
name: sac_residual_safe
abstain_margins: [0.0, 0.0001, 0.0003, 0.001, 0.003, 0.01, 0.03, 0.1]
validation_motions: 5
