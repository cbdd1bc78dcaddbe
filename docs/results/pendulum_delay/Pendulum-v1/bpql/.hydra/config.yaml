name: pendulum_delay
protocol: in_sample
env:
  id: Pendulum-v1
  noop_action: null
  segment_steps: 200
  eval_episodes: 10
  final_eval_episodes: 100
  filter:
    source: shifted
    horizon: 200
    n_states: 1024
    spacing: 10
    perturbed_action: 1
    first_action: 0
structure:
  preset: paper_matched
  mass: null
  stiffness: null
  damping: null
  period: null
  damping_ratio: null
  floor_masses: null
  story_stiffnesses: null
  actuator_floor: 0
  building_damping: rayleigh
ground_motion:
  source: default
  dt: null
  units: m/s2
  scale_to_pga: null
  seed: 1992
agent:
  hidden:
  - 64
  - 64
  activation: relu
  learning_rate: 0.001
  optimizer: adam
  loss: huber
  huber_delta: 1.0
  double: false
  gamma: 0.99
  batch_size: 256
  train_every: 1
  updates_per_step: 1
  target_period_episodes: 1
  epsilon_start: 1.0
  epsilon_end: 0.1
  epsilon_decay_fraction: 0.5
  learning_starts_episodes: 5
  buffer_transitions: 100000
  max_grad_norm: .inf
  name: bpql
  learner: bpql
  methods:
  - delay_shifted
  observe: pending
  abstain_margins: []
  validation_motions: 5
  tau: 0.005
  policy_delay: 2
  exploration_noise: 0.1
  target_noise: 0.2
  noise_clip: 0.5
  init_temperature: 1.0
  learn_temperature: true
  target_entropy: null
target:
  n_step: 1
  filter_threshold: 0.15
  filter_bootstrap: after_cut
  filter_interpolation: geometric
  scaling: sum
grid:
  seeds:
  - 0
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  delays:
  - 0.0
  - 1.0
  - 2.0
  - 4.0
  - 8.0
train:
  env_steps: 20000
  episodes: 1000
  chunk_episodes: 10
  devices: null
  checkpoint_every_chunks: 1
eval:
  every_episodes: 10
  records: []
  chance_level: true
  lqr: true
  lqr_r_weight: null
  bounds: true
tracking:
  tensorboard: false
  wandb: false
  wandb_project: jaxrl_delay
figures: true
resume: true
paper_reference: true
