# @package _global_
# The study on the 8-story shear building: devices in stories 1-3, accelerometers at floors 2, 4, 6, 8
# plus the ground; TD3 at delays 0, 10, 20, 50 ms, 5 seeds; trained on synthetic motions, scored on the
# benchmark records beside LQG designed for each delay.
defaults:
  - override /env: building
  - override /ground_motion: synthetic
  - override /agent: td3
name: benchmark_8story
env:
  building: eight_story
  accelerometer_floors: [2, 4, 6, 8]
  episode_steps: 2000
grid: {seeds: [0, 1, 2, 3, 4], delays: [0.0, 0.01, 0.02, 0.05]}
train: {episodes: 500, chunk_episodes: 10}
eval: {every_episodes: 10}
