# The delay-aware learner (one-step DQN on the observation plus the commands in flight) with a network
# sized for its inputs: 120-84 instead of 40-40 (at 20 steps of delay Acrobot's augmented state has 66).
name: delay_aware_wide
methods: [one_step]
observe: pending
hidden: [120, 84]
