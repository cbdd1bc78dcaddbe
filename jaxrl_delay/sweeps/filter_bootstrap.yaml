defaults:
  - config
  - _self_
  - override /methods: filtered
name: sweep_filter_bootstrap
agent: {name: paper}  # the results' agent label: the paper's DQN
hydra:
  # One table for the whole sweep (sweep.md), each job paired by seed against the reference job.
  callbacks:
    sweep_table:
      _target_: jaxrl_delay.analysis.sweep_table.SweepTable
      reference: "target.filter_bootstrap=after_cut"
  sweeper:
    params:
      target.filter_bootstrap: after_cut,geometric
