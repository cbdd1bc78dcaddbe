defaults:
  - config
  - _self_
name: sweep_network_size
hydra:
  # One table for the whole sweep (sweep.md), each job paired by seed against the reference job.
  callbacks:
    sweep_table:
      _target_: jaxrl_delay.analysis.sweep_table.SweepTable
      reference: "agent.hidden=[40,40]"
  sweeper:
    params:
      agent.hidden: "[20,20],[40,40],[80,80],[40,40,40]"
