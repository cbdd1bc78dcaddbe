# @package _global_
# Study part `synthetic_training`: trained on a fresh synthetic motion every episode, scored on
# real records (experiment=generalisation: conf/held_out/trained_on_synthetic.yaml).
defaults:
  - /study_setup: job  # 10 seeds, 400 episodes
  - _self_
  - override /experiment: generalisation
name: synthetic_training  # the job's folder (hydra.sweep.subdir) and its results' name
grid: {delays: [0.0, 5.0]}
