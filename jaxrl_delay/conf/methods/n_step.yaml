# n-step targets (n = target.n_step, 10 by default).
names: [n_step]
