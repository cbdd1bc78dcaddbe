# @package _global_
# Delay-curve job `held_out`: held out: trained on a fresh synthetic motion every episode, scored
# on the records of conf/held_out/trained_on_synthetic.yaml, at the same 11 delays.
defaults:
  - _self_
  - override /experiment: delay_curve_held_out
name: held_out  # the job's folder (hydra.sweep.subdir) and its results' name
