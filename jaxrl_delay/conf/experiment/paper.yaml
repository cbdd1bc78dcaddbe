# @package _global_
# The paper's protocol on the structure exactly as stated (T = 0.1 s, damping ratio 0.994),
# trained and scored on the Lucerne 260 record (in-sample, as the paper does).
defaults:
  - override /agent: paper  # compares the paper's two learners (agent=X on the command line still wins)
  - override /structure: paper
  - override /ground_motion: lucerne260
name: paper
grid: {seeds: [0, 1, 2, 3, 4], delays: [0.0, 5.0, 10.0]}
agent: {target_period_episodes: 50}
