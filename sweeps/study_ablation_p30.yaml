# Study part `ablation_p30`: ablation: filter threshold p = 30 %; the filtered learner alone,
# paired with the `methods` part's runs.
# One job, into multirun/study/ablation_p30/:
#   python -m jaxrl_delay -m --config-dir sweeps --config-name study_ablation_p30
# Every job of the study, here or on a SLURM cluster: sweeps/_study.yaml.
defaults:
  - _study
  - _self_
name: ablation_p30  # the job's folder (hydra.sweep.subdir) and its results' name
hydra:
  sweeper:
    # The job's overrides (written to its .hydra/overrides.yaml; the report shows them).
    params:
      experiment: paper_matched
      grid.seeds: "[0,1,2,3,4,5,6,7,8,9]"
      train.episodes: "400"
      grid.delays: "[0.0,5.0]"
      agent.methods: "[filtered]"
      eval.lqr: "false"
      target.filter_threshold: "0.30"
