# The paper's comparison: the one-step target (its baseline) and the filtered target (its "enhanced"
# method), side by side in one program. The main job's default.
names: [one_step, filtered]
