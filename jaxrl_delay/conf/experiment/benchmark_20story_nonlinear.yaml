# @package _global_
# The benchmark's yielding 20-story frame (env=building_yielding): its 25 devices, accelerometers at
# floors 4, 8, 12, 16, 20 plus the ground; delays 0, 10, 20 ms, 5 seeds; trained on synthetic motions
# (float32), scored on the benchmark's ten cases (its own record files, padded to t_f) by J1-J17
# beside the sample controller on the same frame. The learners: sweeps/benchmark_20story_nonlinear.yaml.
defaults:
  - override /env: building_yielding
  - override /ground_motion: synthetic
  - override /agent: td3
  - override /methods: one_step
  - override /grid: benchmark
  - _self_
name: benchmark_20story_nonlinear
grid: {delays: [0.0, 0.01, 0.02]}
env: {episode_steps: 2000}  # 20 s of synthetic motion per episode
train: {slots: 100, chunk_slots: 10}
eval: {every_slots: 10}
# The linear 20-story study's sizes (experiment=benchmark_20story).
agent: {hidden: [64, 64], batch_size: 64, train_every: 4, buffer_transitions: 60000}
# Fewer validation draws than env=building's 5: each is a 20 s rollout of the frame per margin and run.
abstain: {validation_motions: 3}
