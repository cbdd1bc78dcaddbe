# @package _global_
# The building pipeline in about a minute on 2 CPU cores (CI-sized): TD3 on the Ohtori 3-story,
# trained on synthetic motions, scored on the benchmark records (J criteria) beside LQG.
defaults:
  - benchmark  # env=building, synthetic training motions, TD3, the benchmark's delays
  - _self_
name: benchmark_3story
# The records that ship with the package; El Centro needs your copy of the PEER file
# (env.records=[El Centro,Kobe,Northridge] with $JAXRL_DELAY_RECORDS set: see jaxrl_delay/data/records/README.md).
env: {building: ohtori_3story, episode_steps: 200, records: [Kobe, Northridge]}
grid: {seeds: [0, 1], delays: [0.0, 0.02]}
train: {slots: 4, chunk_slots: 2}
eval: {every_slots: 2, bounds: false}  # the hindsight LQR rows (eval.bounds=true) add about a minute here
agent: {hidden: [32, 32], batch_size: 64, train_every: 4, buffer_transitions: 2000}
