# The paper's enhanced method: targets weighted by the reward response filter.
names: [filtered]
