# @package _global_
# Study part `delay_predicted`: one-step DQN that observes the Smith predictor's state (2 more
# inputs), against the `methods` part's one-step runs.
defaults:
  - /held_out: trained_on_lucerne260  # eval.records: conf/held_out/trained_on_lucerne260.yaml
  - _self_
  - override /experiment: paper_matched
  - override /agent: delay_predicted
name: delay_predicted  # the job's folder (hydra.sweep.subdir) and its results' name
grid:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  delays: [5.0, 10.0]
train:
  episodes: 400
eval:
  lqr: false
