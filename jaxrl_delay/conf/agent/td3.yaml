# TD3 (Fujimoto et al., 2018) for continuous actions: twin critics, a delayed actor update and
# target policy smoothing; SB3's and rl-zoo's settings. Needs a continuous env (env.action=continuous,
# or a gymnax env with a Box action space). Every method (agent.methods) runs as for DQN.
name: td3
learner: td3
methods: [one_step]
hidden: [256, 256]
learning_rate: 1.0e-3
batch_size: 256
train_every: 1
updates_per_step: 1
learning_starts_episodes: 1
buffer_transitions: 100000
max_grad_norm: .inf
tau: 0.005
policy_delay: 2
exploration_noise: 0.1
target_noise: 0.2
noise_clip: 0.5
