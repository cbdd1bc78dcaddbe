# One-step DQN that also observes where the forces in flight will have taken the structure when its
# own command first acts (the Smith predictor's state, without ground motion): two inputs instead of
# d_max, so it trains at the speed of the plain learner.
name: delay_predicted
methods: [one_step]
observe: predicted
