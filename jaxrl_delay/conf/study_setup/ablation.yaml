# @package _global_
# An ablation of the study (sweeps/study_part/ablation_*): the paper's DQN at delays 0 and 5 s, 10 seeds,
# 400 episodes, without the LQR rows; each ablation changes one thing and is paired with the `methods` job.
defaults:
  - job
  - _self_
agent: {name: paper}  # the results' agent label, as in the archived runs (docs/results/)
grid:
  delays: [0.0, 5.0]
eval:
  lqr: false
