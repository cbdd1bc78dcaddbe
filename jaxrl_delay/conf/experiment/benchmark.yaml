# @package _global_
# TD3 on a benchmark building (env=building, env.building picks it; the Ohtori 3-story by default):
# trained on a fresh synthetic motion every episode, scored on the benchmark records (J criteria) beside
# LQG designed for each delay. The base of experiment=benchmark_3story, benchmark_8story, benchmark_20story.
defaults:
  - override /env: building
  - override /ground_motion: synthetic
  - override /agent: td3
  - override /methods: one_step
  - override /grid: benchmark
name: benchmark
