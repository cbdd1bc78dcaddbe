# Study part `ablation_penalty_per_N`: ablation: the paper's literal force penalty, 0.005 per N,
# against the `methods` part.
# One job, into multirun/study/ablation_penalty_per_N/:
#   python -m jaxrl_delay -m --config-dir sweeps --config-name study_ablation_penalty_per_N
# Every job of the study, here or on a SLURM cluster: sweeps/_study.yaml.
defaults:
  - _study
  - _self_
name: ablation_penalty_per_N  # the job's folder (hydra.sweep.subdir) and its results' name
hydra:
  sweeper:
    # The job's overrides (written to its .hydra/overrides.yaml; the report shows them).
    params:
      experiment: paper_matched
      grid.seeds: "[0,1,2,3,4,5,6,7,8,9]"
      train.episodes: "400"
      grid.delays: "[0.0,5.0]"
      agent.methods: "[one_step,filtered]"
      eval.lqr: "false"
      env.force_unit: N
