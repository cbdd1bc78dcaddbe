# @package _global_
# The paper's protocol on the structure exactly as stated (T = 0.1 s, damping ratio 0.994),
# trained and scored on the Lucerne 260 record (in-sample, as the paper does).
defaults:
  - override /structure: paper
  - override /ground_motion: lucerne260
name: paper
agent: {target_period_slots: 50}
