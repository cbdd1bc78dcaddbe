defaults:
  - config
  - _self_
name: sweep_target_sync
hydra:
  sweeper:
    params:
      agent.target_period_episodes: 1,50
