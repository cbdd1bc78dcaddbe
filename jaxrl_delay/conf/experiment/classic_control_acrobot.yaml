# @package _global_
# The classic-control study on Acrobot-v1: one job per learner, each vmapping 4 delays x 10 seeds
# (experiment=classic_control). Acrobot's sparse reward has no measurable response filter, so the
# delay-shifted target stands in for it. Run: python -m jaxrl_delay -m experiment=classic_control_acrobot
defaults:
  - classic_control  # the base experiment (AD-DQN's settings)
  - _self_
env:
  id: Acrobot-v1
  noop_action: 1  # no torque
hydra:
  sweep:
    dir: multirun/classic_control/${env.id}
    subdir: ${agent.name}
  sweeper:
    params:
      +learner_part: shifted,delay_aware,delay_aware_wide  # conf/learner_part/
