# @package _global_
# Safe-learner job `held_out`: agent=safe held out at the delay curve's 11 delays, with the delay-
# shifted target beside the one-step one (a lever).
defaults:
  - /study_setup: job  # 10 seeds, 400 episodes
  - _self_
  - override /experiment: delay_curve_held_out
  - override /methods: shifted
  - override /abstain: validated
name: held_out  # the job's folder (hydra.sweep.subdir) and its results' name
agent: {name: safe}  # the results' agent label, as in the archived runs (docs/results/)
observe: predicted
