# The classic-control study on Acrobot-v1 (one job per learner; each job vmaps 4 delays x 10 seeds).
# Acrobot's sparse reward has no measurable response filter, so the delay-shifted target stands in for it:
#   python -m jaxrl_delay -m --config-dir sweeps --config-name classic_control_acrobot
# On a SLURM cluster add: hydra/launcher=submitit_slurm hydra.launcher.partition=<partition>
defaults:
  - config
  - override experiment: classic_control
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
      agent: shifted,delay_aware,delay_aware_wide
