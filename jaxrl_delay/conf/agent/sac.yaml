# SAC (Haarnoja et al., 2018) for continuous actions: a squashed Gaussian actor, twin critics and a
# learned temperature (target entropy -action_dim); rl-zoo's Pendulum settings. Needs a continuous
# env (env.action=continuous, or a gymnax env with a Box action space).
name: sac
learner: sac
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
init_temperature: 1.0
learn_temperature: true
target_entropy: null
