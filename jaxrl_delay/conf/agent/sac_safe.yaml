# The abstaining predicted-state SAC (agent=safe's rule on a continuous learner): after training it
# commands zero force wherever its critic's advantage over zero force (at the actor's mean action)
# is at most margin * |Q(zero force)|. The margin, or "never act", is chosen per run on synthetic
# validation motions from the training distribution, never on a scored record. Its scores are the
# `calibrated` column of results.json (beside `final`, the plain greedy policy).
defaults:
  - sac_predicted
  - _self_
name: sac_safe
abstain_margins: [0.0, 0.0001, 0.0003, 0.001, 0.003, 0.01, 0.03, 0.1]
validation_motions: 5
