# @package _global_
# Classic control under action delays: a gymnax env (env.id, default CartPole-v1) at delays of 0, 5, 10
# and 20 steps, 10 seeds, 500k env steps per run, with AD-DQN's Acrobot settings (Wu et al., ICML 2024,
# their public code): replay 10k, batch 128, Adam 2.5e-4, gamma 0.99, epsilon 1 -> 0.05 over the first
# 200k steps, learning from 10k steps, an update every 5 steps, target sync every 500 steps, squared loss,
# 3-step targets. Two differences: the network is the paper's 2 x 40 unless the agent says otherwise
# (AD-DQN's is 128-64), and the learning rate is constant (AD-DQN anneals it).
# Schedules count 500-step segments: sync every 1 (500 steps), learning after 20 (10k steps).
# The whole study (one multirun per env, one job per learner): experiment=classic_control_cartpole and
# experiment=classic_control_acrobot.
defaults:
  - override /env: gymnax
name: classic_control
grid:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  delays: [0, 5, 10, 20]
train: {env_steps: 500000, chunk_slots: 100}
eval: {every_slots: 100}
target: {n_step: 3}
agent:
  learning_rate: 0.00025
  batch_size: 128
  buffer_transitions: 10000
  gamma: 0.99
  train_every: 5
  target_period_slots: 1
  learning_starts_slots: 20
  epsilon_end: 0.05
  epsilon_decay_fraction: 0.4
  loss: squared
