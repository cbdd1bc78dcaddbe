# One job per delay: python -m jaxrl_delay -m --config-name delays
defaults:
  - config
  - _self_
name: sweep_delays
hydra:
  # One table for the whole sweep (sweep.md), each job paired by seed against the reference job.
  callbacks:
    sweep_table:
      _target_: jaxrl_delay.analysis.sweep_table.SweepTable
      reference: null
  sweeper:
    params:
      grid.delays: "[0.0],[2.5],[5.0],[7.5],[10.0]"
