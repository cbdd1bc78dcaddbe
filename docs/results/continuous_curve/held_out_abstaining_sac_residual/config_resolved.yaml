name: held_out_abstaining_sac_residual
protocol: held_out
env:
  control_dt: 0.01
  episode_steps: 6000
  d_max_steps: null
  action: continuous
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
  source: synthetic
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
  batch_size: 64
  train_every: 4
  updates_per_step: 1
  target_period_episodes: 1
  epsilon_start: 1.0
  epsilon_end: 0.1
  epsilon_decay_fraction: 0.5
  learning_starts_episodes: 1
  buffer_transitions: 60000
  max_grad_norm: .inf
  name: sac_residual_safe
  learner: sac
  methods:
  - one_step
  observe: predicted
  abstain_margins:
  - 0.0
  - 0.0001
  - 0.0003
  - 0.001
  - 0.003
  - 0.01
  - 0.03
  - 0.1
  validation_motions: 5
  residual_on: lqr_tuned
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
  - 0.01
  - 0.02
  - 0.05
  - 0.1
  - 0.2
  - 0.5
  - 1.0
  - 2.0
  - 5.0
  - 10.0
train:
  env_steps: null
  episodes: 30
  chunk_episodes: 10
  devices: null
  checkpoint_every_chunks: 1
eval:
  every_episodes: 10
  records:
  - /work/shared/data/records/RSN879_LANDERS_LCN260.AT2
  - /work/shared/data/records/RSN879_LANDERS_LCN345.AT2
  - /work/shared/data/records/RSN6_IMPVALL.I_I-ELC180.AT2
  chance_level: false
  lqr: false
  lqr_r_weight: null
  bounds: false
tracking:
  tensorboard: false
  wandb: false
  wandb_project: jaxrl_delay
figures: false
resume: true
paper_reference: true
