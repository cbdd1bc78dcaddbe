# The paper's p (the filter is cut where it falls below p of its peak).
defaults:
  - config
  - _self_
name: sweep_filter_threshold
grid: {methods: [filtered]}
hydra:
  sweeper:
    params:
      target.filter_threshold: 0.05,0.15,0.30
