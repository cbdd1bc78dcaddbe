# Abstention validated per run: after training the policy acts (or adds its correction, with a residual)
# only where its critic's advantage over the idle action (zero force, or a zero correction: the base
# controller alone) exceeds margin * |Q(idle)|. The margin, or "never act", is chosen per run on
# synthetic validation motions from the training distribution, never on a scored record. Its scores are
# the `abstaining` policy of results.csv (beside `final`, the plain greedy policy).
margins: [0.0, 0.0001, 0.0003, 0.001, 0.003, 0.01, 0.03, 0.1]
validation_motions: 5
validation_intensities: [1.0]
