# @package _global_
# The continuous delay curve, in-sample: paper_matched with a continuous force (env.action=continuous)
# trained and scored on Lucerne 260 at the delay curve's eleven delays (a traced axis: one program).
# The learner is agent=sac by default (agent=td3, observe=predicted, abstain=validated, ... on the
# command line win); every learner gets the same 2 x 64 networks, batch and update rate, sized so
# that 55 runs train in minutes on a 2-core CPU. The held-out protocol is
# experiment=continuous_curve_held_out; sweeps/continuous_curve.yaml runs the whole study.
defaults:
  - override /agent: sac
  - override /methods: one_step
  - override /structure: paper_matched
  - override /ground_motion: lucerne260
  - override /grid: delay_curve  # 11 delays from 0 to 10 s, 5 seeds
name: continuous_curve
env: {action: continuous}
agent:
  hidden: [64, 64]
  batch_size: 64
  train_every: 4
  buffer_transitions: 60000
train: {slots: 30}
eval: {lqr: false, chance_level: false}
