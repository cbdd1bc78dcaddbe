defaults:
  - config
  - _self_
name: sweep_filter_bootstrap
grid: {methods: [filtered]}
hydra:
  sweeper:
    params:
      target.filter_bootstrap: after_cut,geometric
