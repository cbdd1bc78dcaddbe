defaults:
  - config
  - _self_
name: sweep_target_sync
hydra:
  # One table for the whole sweep (sweep.md), each job paired by seed against the reference job.
  callbacks:
    sweep_table:
      _target_: jaxrl_delay.analysis.sweep_table.SweepTable
      reference: "agent.target_period_slots=1"
  sweeper:
    params:
      agent.target_period_slots: 1,50
