# @package _global_
# The whole pipeline in about a minute on 2 CPU cores (CI runs this).
name: smoke
env: {episode_steps: 400}
grid: {seeds: [0, 1], delays: [0.0, 0.5, 1.0]}
train: {slots: 6, chunk_slots: 2}
eval: {every_slots: 2}
agent: {buffer_transitions: 2000}
