# Any discrete-action gymnax env (env.id) under jd.DelayedAction; grid.delays in the env's own steps.
# Training plays segments of env.segment_steps env steps; the budget is train.env_steps.
# Every key: jaxrl_delay/run/config.py (GymnaxEnvConf).
defaults:
  - gymnax_schema
  - _self_
