# @package _global_
# The delay curve, in-sample: paper_matched trained and scored on Lucerne 260 at eleven delays from
# 0 to 10 s (the delays are a traced axis: one program per method set). The held-out protocol is
# experiment=delay_curve_held_out; the predicted-state learner adds agent=delay_predicted (its
# observation is wider, so it is its own program). `python -m jaxrl_delay.analysis.delay_curve`
# runs all four and draws the curve.
defaults:
  - override /agent: delay_curve  # agent=X on the command line still wins
  - override /structure: paper_matched
  - override /ground_motion: lucerne260
name: delay_curve
grid:
  seeds: [0, 1, 2, 3, 4]
  delays: [0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]
train: {episodes: 400}
eval: {lqr: false}
