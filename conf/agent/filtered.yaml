# @package _global_
# The paper's enhanced method: targets weighted by the reward response filter.
agent:
  name: filtered
grid:
  methods: [filtered]
