# @package _global_
# Train on a fresh synthetic motion every episode; score on real records never seen in training.
defaults:
  - override /ground_motion: synthetic
name: generalisation
protocol: held_out
# A fresh synthetic motion every episode, drawn inside the training program from the run's key.
eval:
  every_episodes: 10
  records:
    - ${records:}/RSN879_LANDERS_LCN260.AT2
    - ${records:}/RSN879_LANDERS_LCN345.AT2
    - ${records:}/RSN6_IMPVALL.I_I-ELC180.AT2
