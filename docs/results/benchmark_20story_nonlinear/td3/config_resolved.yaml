name: benchmark_20story_nonlinear
env:
  id: BuildingYielding-v0
  building: ohtori_20story
  devices_per_story: null
  force_cap: 1000000.0
  accelerometer_floors:
  - 4
  - 8
  - 12
  - 16
  - 20
  drift_stories: []
  observe_ground: true
  full_state: false
  noise_rms: 0.0
  actuator_lag_s: null
  control_dt: 0.01
  episode_steps: 2000
  d_max_steps: null
  reward_weights:
  - 1.0
  - 1.0
  reward_criteria: peak
  force_penalty: 0.0
  correction_scale: 1.0
  records:
  - benchmark El Centro
  - benchmark Hachinohe
  - benchmark Northridge
  - benchmark Kobe
  intensities: null
  records_folder: null
  max_iter: 60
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
  gamma: 0.99
  tau: 0.005
  batch_size: 64
  train_every: 4
  updates_per_step: 1
  learning_starts_slots: 1
  buffer_transitions: 60000
  max_grad_norm: .inf
  policy_delay: 2
  exploration_noise: 0.1
  target_noise: 0.2
  noise_clip: 0.5
  learner: td3
  name: td3
observe: paper
residual: none
abstain:
  margins: []
  validation_motions: 3
  validation_intensities:
  - 1.0
methods:
  names:
  - one_step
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
train:
  env_steps: null
  slots: 100
  chunk_slots: 10
  devices: null
  checkpoint_every_chunks: 1
eval:
  every_slots: 10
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
