# @package _global_
# The paper's protocol on the structure that reproduces its reported peaks (T = 0.285 s, 1 %),
# trained and scored on the Lucerne 260 record (in-sample, as the paper does).
defaults:
  - override /agent: paper  # compares the paper's two learners (agent=X on the command line still wins)
  - override /structure: paper_matched
  - override /ground_motion: lucerne260
name: paper_matched_lucerne
grid: {seeds: [0, 1, 2, 3, 4], delays: [0.0, 5.0, 10.0]}
