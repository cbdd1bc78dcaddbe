# Any gymnax env (env.id) with a discrete or Box action space under jd.DelayedAction; grid.delays in its own steps.
# Training plays segments of env.segment_steps env steps; the budget is train.env_steps.
# Every key: jaxrl_delay/run/config.py (GymnaxEnvConf).
defaults:
  - gymnax_schema
  - _self_
