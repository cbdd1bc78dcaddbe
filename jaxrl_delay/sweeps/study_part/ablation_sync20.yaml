# @package _global_
# Study part `ablation_sync20`: ablation: the paper's 20 target syncs over the run (every 20 of
# 400 episodes) instead of every episode, against the `methods` part.
defaults:
  - /study_setup: ablation  # 10 seeds, 400 episodes, delays 0 and 5 s, no LQR rows
  - _self_
  - override /experiment: paper_matched
name: ablation_sync20  # the job's folder (hydra.sweep.subdir) and its results' name
agent:
  target_period_slots: 20  # train.slots / 20: set both together
