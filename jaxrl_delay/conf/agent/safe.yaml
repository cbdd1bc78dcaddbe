# A learner for delayed actuators that does no harm where it cannot help: it observes the Smith
# predictor's state (where the forces in flight take the structure), trains the one-step target, and
# after training abstains (commands zero force) wherever its advantage over zero force is at most
# margin * |Q(zero force)|. The margin, or "never act", is chosen per run on synthetic validation
# motions from the training distribution, never on a scored record.
# Its scores are the `calibrated` column of results.json (beside `final`, the plain greedy policy).
name: safe
methods: [one_step]
observe: predicted
abstain_margins: [0.0, 0.0001, 0.0003, 0.001, 0.003, 0.01, 0.03, 0.1]
validation_motions: 5
