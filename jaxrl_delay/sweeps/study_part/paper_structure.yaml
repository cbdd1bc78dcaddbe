# @package _global_
# Study part `paper_structure`: the structure exactly as the paper states it (T = 0.1 s, damping
# ratio 0.994), delay 0.
defaults:
  - /study_setup: job  # 10 seeds, 400 episodes
  - _self_
  - override /experiment: paper
name: paper_structure  # the job's folder (hydra.sweep.subdir) and its results' name
grid: {delays: [0.0]}
