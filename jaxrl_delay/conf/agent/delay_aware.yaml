# One-step DQN that also observes the forces in flight (padded to d_max, zero beyond the delay).
name: delay_aware
methods: [one_step]
observe: pending
