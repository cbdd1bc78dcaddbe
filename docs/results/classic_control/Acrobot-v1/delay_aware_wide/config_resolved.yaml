name: classic_control
protocol: in_sample
env:
  id: Acrobot-v1
  noop_action: 1
  segment_steps: 500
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
  - 120
  - 84
  activation: relu
  learning_rate: 0.00025
  optimizer: adam
  loss: squared
  huber_delta: 1.0
  double: false
  gamma: 0.99
  batch_size: 128
  train_every: 5
  updates_per_step: 1
  target_period_episodes: 1
  epsilon_start: 1.0
  epsilon_end: 0.05
  epsilon_decay_fraction: 0.4
  learning_starts_episodes: 20
  buffer_transitions: 10000
  max_grad_norm: 10.0
  name: delay_aware_wide
  methods:
  - one_step
  observe: pending
  abstain_margins: []
  validation_motions: 5
target:
  n_step: 3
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
  - 5.0
  - 10.0
  - 20.0
train:
  env_steps: 500000
  episodes: 1000
  chunk_episodes: 100
  devices: null
  checkpoint_every_chunks: 1
eval:
  every_episodes: 100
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
