# BPQL (Kim et al., NeurIPS 2023) on SAC: the critic learns on the delay-free state, the actor acts on
# the augmented state (the actions in flight appended). Its target is the delay-shifted one (n steps
# after the action takes effect: target.n_step; 1 is the paper's). SAC's settings otherwise.
name: bpql
learner: bpql
methods: [delay_shifted]
observe: pending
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
