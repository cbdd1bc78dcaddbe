# @package _global_
# The study on the Ohtori 20-story: the benchmark sample controller's 25 devices and accelerometers at
# floors 4, 8, 12, 16, 20 plus the ground; TD3 at delays 0, 10, 20, 50 ms, 5 seeds; trained on
# synthetic motions, scored on the benchmark records beside LQG designed for each delay.
# The abstaining TD3: agent=td3_abstaining; TD3 correcting the LQG: agent=td3_lqg_residual; all three:
# sweeps/benchmark_20story.yaml.
defaults:
  - override /env: building
  - override /ground_motion: synthetic
  - override /agent: td3
name: benchmark_20story
env:
  building: ohtori_20story
  devices_per_story: null   # the preset's 25: 4, 2, 2, then 1 per story
  accelerometer_floors: [4, 8, 12, 16, 20]
  episode_steps: 2000       # 20 s of synthetic motion per episode
grid: {seeds: [0, 1, 2, 3, 4], delays: [0.0, 0.01, 0.02, 0.05]}
train: {episodes: 100, chunk_episodes: 10}
eval: {every_episodes: 10}
# The continuous curve's sizes, so that 20 runs of 200k env steps train in minutes on 2 CPU cores.
agent: {hidden: [64, 64], batch_size: 64, train_every: 4, buffer_transitions: 60000}
