# The paper's p (the filter is cut where it falls below p of its peak).
defaults:
  - config
  - _self_
  - override /methods: filtered
name: sweep_filter_threshold
agent: {name: paper}  # the results' agent label: the paper's DQN
hydra:
  # One table for the whole sweep (sweep.md), each job paired by seed against the reference job.
  callbacks:
    sweep_table:
      _target_: jaxrl_delay.analysis.sweep_table.SweepTable
      reference: "target.filter_threshold=0.15"
  sweeper:
    params:
      target.filter_threshold: 0.05,0.15,0.30
