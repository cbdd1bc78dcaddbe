# A benchmark building (env.building) with one continuous action per device: the command [-1, 1] times
# the device's cap [N], delayed by grid.delays (seconds, whole control steps), optionally lagged.
# Floors as engineers number them: accelerometer_floors 1 = the first floor above the ground (null:
# every floor), drift_stories 1 = the story between the ground and floor 1 (converted to the env's
# 0-based indices). Training: a fresh synthetic motion every episode (ground_motion=synthetic); the
# benchmark records (env.records: El Centro, Kobe, Northridge) are held out and scored at the end
# (J criteria, beside LQG and full-state LQR). Continuous learners only (agent=td3, sac, ...).
# Every key and its default: jaxrl_delay/run/config.py (BuildingEnvConf).
# Other records: Kobe FP, Northridge FP, Landers LCN260, Landers LCN345. Kobe and Northridge ship with
# the package; El Centro (RSN6_IMPVALL.I_I-ELC180.AT2) and Landers (RSN879_LANDERS_LCN260.AT2,
# RSN879_LANDERS_LCN345.AT2) are PEER NGA-West2 files you download (https://ngawest2.berkeley.edu)
# into the folder named by $JAXRL_DELAY_RECORDS.
defaults:
  - building_schema
  - _self_
