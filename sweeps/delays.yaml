# One job per delay: python -m jaxrl_delay -m --config-dir sweeps --config-name delays
defaults:
  - config
  - _self_
name: sweep_delays
hydra:
  sweeper:
    params:
      grid.delays: "[0.0],[2.5],[5.0],[7.5],[10.0]"
