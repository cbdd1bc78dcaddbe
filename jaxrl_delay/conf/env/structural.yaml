# The structure (the `structure` group) shaken by an earthquake (the `ground_motion` group), with an
# actuator whose force acts after a delay; grid.delays in seconds. Every key: jaxrl_delay/run/config.py (EnvConf).
defaults:
  - structural_schema
  - _self_
