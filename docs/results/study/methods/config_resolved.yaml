name: methods
protocol: in_sample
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
  source: ../shared/data/records/RSN879_LANDERS_LCN260.AT2
  dt: null
  units: m/s2
  scale_to_pga: null
  seed: 1992
env:
  control_dt: 0.01
  episode_steps: 6000
  d_max_steps: null
  force_max: 10000.0
  n_actions: 11
  reward_weights:
  - 1.0
  - 1.0
  - 1.0
  force_penalty: 0.005
  force_unit: kN
  penalise: applied
  acceleration: relative
  ground_interpolation: linear
  observe_pending: false
  normalise_observation: true
agent:
  name: dqn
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
  - 5
  - 6
  - 7
  - 8
  - 9
  delays:
  - 0.0
  - 5.0
  - 10.0
  methods:
  - one_step
  - n_step
  - delay_shifted
  - filtered
train:
  episodes: 400
  chunk_episodes: 10
  devices: null
  checkpoint_every_chunks: 1
eval:
  every_chunks: 1
  records:
  - /work/shared/data/records/RSN879_LANDERS_LCN345.AT2
  - /work/shared/data/records/RSN6_IMPVALL.I_I-ELC180.AT2
  - /work/shared/data/records/elCentro.AT2
  chance_level: true
  lqr: true
  lqr_r_weight: null
figures: true
resume: true
paper_reference: true
