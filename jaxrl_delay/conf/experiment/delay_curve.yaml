# @package _global_
# The delay curve, in-sample: paper_matched trained and scored on Lucerne 260 at eleven delays from
# 0 to 10 s (the delays are a traced axis: one program per method set). The held-out protocol is
# experiment=delay_curve_held_out; the predicted-state learner adds observe=predicted methods=one_step
# (its observation is wider, so it is its own program). `python -m jaxrl_delay.analysis.delay_curve`
# runs all four and draws the curve.
defaults:
  - override /methods: delay_curve  # methods=X on the command line still wins
  - override /structure: paper_matched
  - override /ground_motion: lucerne260
  - override /grid: delay_curve
name: delay_curve
train: {slots: 400}
eval: {lqr: false}
