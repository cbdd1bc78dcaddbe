# One-step targets (the paper's baseline).
names: [one_step]
