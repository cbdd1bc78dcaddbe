# @package _global_
# One-step DQN that also observes where the forces in flight will have taken the structure when its
# own command first acts (the Smith predictor's state, without ground motion): two inputs instead of
# d_max, so it trains at the speed of the plain learner.
agent:
  name: delay_predicted
env:
  observe_predicted: true
grid:
  methods: [one_step]
