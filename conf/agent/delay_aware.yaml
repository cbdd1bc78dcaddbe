# @package _global_
# One-step DQN that also observes the forces in flight (padded to d_max, zero beyond the delay).
agent:
  name: delay_aware
env:
  observe_pending: true
grid:
  methods: [one_step]
