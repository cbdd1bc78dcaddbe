# @package _global_
# The paper's protocol on the structure that reproduces its reported peaks (T = 0.285 s, 1 %),
# trained and scored on the Lucerne 260 record (in-sample, as the paper does).
defaults:
  - override /structure: paper_matched
  - override /ground_motion: lucerne260
name: paper_matched_lucerne
