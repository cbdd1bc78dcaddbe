# DQN, the paper's learner (discrete actions: the structural env's 11 force levels, or a discrete gymnax
# env): MLP 2 x 40, replay 60000, batch 50, epsilon 1 -> 0.1. Every key and its default:
# jaxrl_delay/learn/dqn.py (DQNConfig); target_period_slots and learning_starts_slots count slots.
defaults:
  - dqn_schema
  - _self_
