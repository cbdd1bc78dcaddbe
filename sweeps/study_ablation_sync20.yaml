# Study part `ablation_sync20`: ablation: the paper's 20 target syncs over the run (every 20 of
# 400 episodes) instead of every episode, against the `methods` part.
# One job, into multirun/study/ablation_sync20/:
#   python -m jaxrl_delay -m --config-dir sweeps --config-name study_ablation_sync20
# Every job of the study, here or on a SLURM cluster: sweeps/_study.yaml.
defaults:
  - _study
  - _self_
name: ablation_sync20  # the job's folder (hydra.sweep.subdir) and its results' name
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
      agent.target_period_episodes: "20"  # train.episodes / 20: set both together
