# @package _global_
# The study on the Ohtori 20-story: the benchmark sample controller's 25 devices and accelerometers at
# floors 4, 8, 12, 16, 20 plus the ground; TD3 at delays 0, 10, 20, 50 ms, 5 seeds; trained on
# synthetic motions, scored on the benchmark records beside LQG designed for each delay.
# The abstaining TD3: abstain=validated 'abstain.margins=[0.0,0.0001,0.001,0.01,0.1]'; TD3 correcting
# the LQG: residual=lqg; all three: sweeps/benchmark_20story.yaml.
defaults:
  - benchmark  # env=building, synthetic training motions, TD3, the benchmark's delays
  - _self_
name: benchmark_20story
env:
  building: ohtori_20story
  devices_per_story: null   # the preset's 25: 4, 2, 2, then 1 per story
  accelerometer_floors: [4, 8, 12, 16, 20]
  episode_steps: 2000       # 20 s of synthetic motion per episode
train: {slots: 100, chunk_slots: 10}
eval: {every_slots: 10}
# The continuous curve's sizes, so that 20 runs of 200k env steps train in minutes on 2 CPU cores.
agent: {hidden: [64, 64], batch_size: 64, train_every: 4, buffer_transitions: 60000}
