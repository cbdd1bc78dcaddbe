# @package _global_
# Study part `methods`: every learner that shares one program (one-step, n-step, delay-shifted and
# filtered DQN) on paper_matched, trained and scored on Lucerne 260, and scored on the held-out
# records of conf/held_out/trained_on_lucerne260.yaml.
defaults:
  - /study_setup: job  # 10 seeds, 400 episodes
  - /held_out: trained_on_lucerne260  # eval.records: conf/held_out/trained_on_lucerne260.yaml
  - _self_
  - override /experiment: paper_matched
name: methods  # the job's folder (hydra.sweep.subdir) and its results' name
agent: {name: paper}  # the results' agent label, as in the archived runs (docs/results/)
methods: {names: [one_step, n_step, delay_shifted, filtered]}
