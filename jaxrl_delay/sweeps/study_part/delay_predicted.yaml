# @package _global_
# Study part `delay_predicted`: one-step DQN that observes the Smith predictor's state (2 more
# inputs), against the `methods` part's one-step runs.
defaults:
  - /study_setup: job  # 10 seeds, 400 episodes
  - /held_out: trained_on_lucerne260  # eval.records: conf/held_out/trained_on_lucerne260.yaml
  - _self_
  - override /experiment: paper_matched
  - override /methods: one_step
name: delay_predicted  # the job's folder (hydra.sweep.subdir) and its results' name
grid: {delays: [5.0, 10.0]}
eval:
  lqr: false
observe: predicted
