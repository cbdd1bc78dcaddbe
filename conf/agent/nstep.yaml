# @package _global_
agent:
  name: nstep
grid:
  methods: [n_step]
target:
  n_step: 10
