# @package _global_
# Study part `ablation_sync20`: ablation: the paper's 20 target syncs over the run (every 20 of
# 400 episodes) instead of every episode, against the `methods` part.
defaults:
  - _self_
  - override /experiment: paper_matched
name: ablation_sync20  # the job's folder (hydra.sweep.subdir) and its results' name
grid:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  delays: [0.0, 5.0]
train:
  episodes: 400
agent:
  methods: [one_step, filtered]
  target_period_episodes: 20  # train.episodes / 20: set both together
eval:
  lqr: false
