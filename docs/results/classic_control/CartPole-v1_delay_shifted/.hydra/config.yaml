env_id: CartPole-v1
noop_action:
- 0
- 1
delays:
- 0
- 5
- 10
- 20
methods:
- delay_shifted
seeds: 10
first_seed: 0
env_steps: 500000
segment_steps: 500
eval_every_steps: 50000
eval_episodes: 10
final_eval_episodes: 100
n_step: 3
agent:
  hidden:
  - 40
  - 40
  learning_rate: 0.00025
  batch_size: 128
  buffer_transitions: 10000
  gamma: 0.99
  train_every: 5
  target_period_steps: 500
  learning_starts_steps: 10000
  epsilon_end: 0.05
  epsilon_decay_steps: 200000
  loss: squared
filter:
  source: shifted
  threshold: 0.15
  horizon: 200
  n_states: 1024
  spacing: 10
  perturbed_action: 1
  first_action: 0
  bootstrap: after_cut
  scaling: sum
