# The paper's comparison: one-step DQN (the baseline) and the filtered target (its "enhanced"
# method), side by side in one program. The main job's default.
name: paper
methods: [one_step, filtered]
