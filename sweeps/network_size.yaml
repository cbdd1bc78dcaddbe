defaults:
  - config
  - _self_
name: sweep_network_size
hydra:
  sweeper:
    params:
      agent.hidden: "[20,20],[40,40],[80,80],[40,40,40]"
