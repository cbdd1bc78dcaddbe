# 0.005 per N is the paper's literal value; it outweighs the whole response reward at 600 N.
defaults:
  - config
  - _self_
name: sweep_force_penalty
hydra:
  # One table for the whole sweep (sweep.md), each job paired by seed against the reference job.
  callbacks:
    sweep_table:
      _target_: jaxrl_delay.analysis.sweep_table.SweepTable
      reference: "env.force_penalty=0.005;env.force_unit=kN"
  sweeper:
    params:
      env.force_penalty: 0.0,0.005,0.05
      env.force_unit: kN,N
