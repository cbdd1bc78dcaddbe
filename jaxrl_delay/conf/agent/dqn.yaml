# The paper's learner: MLP 2 x 40, replay 60000, batch 50, epsilon 1 -> 0.1; one-step targets.
name: dqn
methods: [one_step]
