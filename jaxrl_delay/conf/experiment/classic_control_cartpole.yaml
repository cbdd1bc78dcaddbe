# @package _global_
# The classic-control study on CartPole-v1: one job per learner, each vmapping 4 delays x 10 seeds
# (experiment=classic_control). Run: python -m jaxrl_delay -m experiment=classic_control_cartpole
defaults:
  - classic_control  # the base experiment (AD-DQN's settings)
  - _self_
env:
  id: CartPole-v1
  noop_action: [0, 1]  # CartPole has no noop: the pushes alternate while the line fills
hydra:
  sweep:
    dir: multirun/classic_control/${env.id}
    subdir: ${agent.name}
  sweeper:
    params:
      +learner_part: paper,delay_shifted,delay_aware,delay_aware_wide  # conf/learner_part/
