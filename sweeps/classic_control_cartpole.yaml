# The classic-control study on CartPole-v1 (one job per learner; each job vmaps 4 delays x 10 seeds):
#   python -m jaxrl_delay -m --config-dir sweeps --config-name classic_control_cartpole
# On a SLURM cluster add: hydra/launcher=submitit_slurm hydra.launcher.partition=<partition>
# Report (with the Acrobot jobs): python -m jaxrl_delay.analysis.classic_control multirun/classic_control
defaults:
  - config
  - override experiment: classic_control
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
      agent: paper,delay_shifted,delay_aware,delay_aware_wide
