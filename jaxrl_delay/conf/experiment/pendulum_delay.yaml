# @package _global_
# Pendulum-v1 under action delays of 0, 1, 2, 4 and 8 steps (0 to 0.4 s at its 0.05 s step): SAC on
# the delayed observation, SAC on the augmented state and BPQL, 10 seeds, 20k env steps per run,
# one job per learner. Run: python -m jaxrl_delay -m experiment=pendulum_delay
# Report: python -m jaxrl_delay.analysis.classic_control multirun/pendulum_delay
defaults:
  - override /env: gymnax
  - override /agent: sac
  - override /methods: one_step
name: pendulum_delay
env:
  id: Pendulum-v1
  segment_steps: 200  # one episode per segment
  eval_episodes: 10
  final_eval_episodes: 100
grid:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  delays: [0, 1, 2, 4, 8]
train: {env_steps: 20000, chunk_slots: 10}
eval: {every_slots: 10}
target: {n_step: 1}  # BPQL's one-step target after the delay
agent:
  hidden: [64, 64]  # 256-256 (rl-zoo's) takes 16x the arithmetic per update on a 2-core CPU
  learning_starts_slots: 5  # 1000 random steps
hydra:
  sweep:
    dir: multirun/${name}
    subdir: ${agent.name}
  sweeper:
    params:
      +learner_part: sac,sac_augmented,bpql  # conf/learner_part/
