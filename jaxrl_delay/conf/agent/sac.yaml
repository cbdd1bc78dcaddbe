# SAC (Haarnoja et al., 2018) for continuous actions: a squashed Gaussian actor, twin critics and a
# learned temperature (target entropy -action_dim); rl-zoo's Pendulum settings. Needs a continuous env
# (env.action=continuous, or a gymnax env with a Box action space). Every key: jaxrl_delay/learn/sac.py.
defaults:
  - sac_schema
  - _self_
learning_rate: 1.0e-3  # rl-zoo's Pendulum setting (the library's default is 3e-4)
