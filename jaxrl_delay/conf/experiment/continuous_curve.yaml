# @package _global_
# The continuous delay curve, in-sample: paper_matched with a continuous force (env.action=continuous)
# trained and scored on Lucerne 260 at the delay curve's eleven delays (a traced axis: one program).
# The learner is agent=sac by default (agent=td3, sac_predicted, td3_predicted, td3_safe, ... on the
# command line win); every learner gets the same 2 x 64 networks, batch and update rate, sized so
# that 55 runs train in minutes on a 2-core CPU. The held-out protocol is
# experiment=continuous_curve_held_out; sweeps/continuous_curve.yaml runs the whole study.
defaults:
  - override /agent: sac
  - override /structure: paper_matched
  - override /ground_motion: lucerne260
name: continuous_curve
env: {action: continuous}
agent:
  hidden: [64, 64]
  batch_size: 64
  train_every: 4
  buffer_transitions: 60000
grid:
  seeds: [0, 1, 2, 3, 4]
  delays: [0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]
train: {episodes: 30}
eval: {lqr: false, chance_level: false}
