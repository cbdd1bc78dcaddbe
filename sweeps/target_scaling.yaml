defaults:
  - config
  - _self_
name: sweep_target_scaling
hydra:
  sweeper:
    params:
      target.scaling: none,sum
