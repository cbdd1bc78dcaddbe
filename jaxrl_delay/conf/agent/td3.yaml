# TD3 (Fujimoto et al., 2018) for continuous actions: twin critics, a delayed actor update and target
# policy smoothing; SB3's and rl-zoo's settings. Needs a continuous env (env.action=continuous, or a
# gymnax env with a Box action space). Every key: jaxrl_delay/learn/td3.py (TD3Config).
defaults:
  - td3_schema
  - _self_
learning_rate: 1.0e-3  # rl-zoo's Pendulum setting (the library's default is 3e-4)
