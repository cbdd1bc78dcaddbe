# A benchmark building (env.building) with one continuous action per device: the command [-1, 1] times
# the device's cap [N], delayed by grid.delays (seconds, whole control steps), optionally lagged.
# Floors as engineers number them: accelerometer_floors 1 = the first floor above the ground (null:
# every floor), drift_stories 1 = the story between the ground and floor 1 (converted to the env's
# 0-based indices). Training: a fresh synthetic motion every episode (ground_motion=synthetic); the
# benchmark records are held out and scored at the end (J criteria, beside LQG and full-state LQR).
# Continuous learners only (agent=td3, sac, sac_augmented). Every key: jaxrl_delay/run/config.py (BuildingEnvConf).
defaults:
  - building_schema
  - _self_
id: Building-v0
building: ohtori_3story
devices_per_story: null   # null: the preset's layout
force_cap: 1.0e6          # N per device
accelerometer_floors: null
drift_stories: []
observe_ground: true
full_state: false
noise_rms: 0.0            # relative to each sensor's uncontrolled peak
actuator_lag_s: null      # s
control_dt: 0.01          # s
episode_steps: 2000
d_max_steps: null         # null: the grid's longest delay
reward_weights: [1.0, 1.0]  # peak drift ratio, peak absolute acceleration terms
force_penalty: 0.0
correction_scale: 1.0     # agent.residual_on=lqg: the correction's reach, a fraction of each cap
# The benchmark's records; also Kobe FP, Northridge FP, Landers LCN260, Landers LCN345. Kobe and
# Northridge ship with the package; El Centro (RSN6_IMPVALL.I_I-ELC180.AT2) and Landers
# (RSN879_LANDERS_LCN260.AT2, RSN879_LANDERS_LCN345.AT2) are PEER NGA-West2 files you download
# (https://ngawest2.berkeley.edu) into the folder named by $JAXRL_DELAY_RECORDS.
records: [El Centro, Kobe, Northridge]
intensities: null         # null: the benchmark's (El Centro 0.5, 1, 1.5; Kobe, Northridge 0.5, 1)
records_folder: null      # null: each record looked up by file name ($JAXRL_DELAY_RECORDS, the shipped ones, ...)
