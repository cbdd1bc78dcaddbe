# n-step DQN (n = target.n_step, 10 by default).
name: nstep
methods: [n_step]
