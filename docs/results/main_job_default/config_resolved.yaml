name: paper_matched
protocol: in_sample
env:
  control_dt: 0.01
  episode_steps: 6000
  d_max_steps: null
  action: discrete
  force_max: 10000.0
  n_actions: 11
  force_levels: null
  reward_weights:
  - 1.0
  - 1.0
  - 1.0
  force_penalty: 0.005
  force_unit: kN
  penalise: applied
  acceleration: relative
  ground_interpolation: linear
  normalise_observation: true
  id: StructuralControl-v0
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
  - 40
  - 40
  activation: relu
  learning_rate: 0.001
  optimizer: adam
  loss: huber
  huber_delta: 1.0
  double: false
  gamma: 0.99
  batch_size: 50
  train_every: 4
  updates_per_step: 1
  target_period_episodes: 1
  epsilon_start: 1.0
  epsilon_end: 0.1
  epsilon_decay_fraction: 0.5
  learning_starts_episodes: 1
  buffer_transitions: 60000
  max_grad_norm: 10.0
  name: paper
  learner: dqn
  methods:
  - one_step
  - filtered
  observe: paper
  abstain_margins: []
  validation_motions: 5
  validation_intensities:
  - 1.0
  residual_on: null
  tau: 0.005
  policy_delay: 2
  exploration_noise: 0.1
  target_noise: 0.2
  noise_clip: 0.5
  init_temperature: 1.0
  learn_temperature: true
  target_entropy: null
target:
  n_step: 10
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
  delays:
  - 0.0
  - 5.0
  - 10.0
train:
  env_steps: null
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
