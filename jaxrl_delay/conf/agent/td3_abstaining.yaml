# TD3 on the plain observation that abstains after training (commands zero force) wherever its
# critic's advantage over zero force is at most margin * |Q(zero force)|, the margin, or "never
# act", chosen per run on synthetic validation motions (env=building: by the benchmark's
# max(J1, J2); env=structural: by the peak displacement). Its scores are the `calibrated` column.
defaults:
  - td3
  - _self_
name: td3_abstaining
abstain_margins: [0.0, 0.0001, 0.001, 0.01, 0.1]
validation_motions: 5
