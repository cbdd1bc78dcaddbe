# @package _global_
# The study on the 8-story shear building: devices in stories 1-3, accelerometers at floors 2, 4, 6, 8
# plus the ground; TD3 at delays 0, 10, 20, 50 ms, 5 seeds; trained on synthetic motions, scored on the
# benchmark records beside LQG designed for each delay.
defaults:
  - benchmark  # env=building, synthetic training motions, TD3, the benchmark's delays
  - _self_
name: benchmark_8story
env:
  building: eight_story
  accelerometer_floors: [2, 4, 6, 8]
  episode_steps: 2000
train: {slots: 500, chunk_slots: 10}
eval: {every_slots: 10}
