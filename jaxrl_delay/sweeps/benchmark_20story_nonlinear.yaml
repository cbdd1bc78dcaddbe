# The study on the benchmark's yielding 20-story frame (experiment=benchmark_20story_nonlinear): the
# learners train on the yielding frame (float32) on synthetic motions and are scored on the
# benchmark's ten cases (its own record files, zero-padded to t_f) by J1-J17, J7-J10 included,
# beside the benchmark's sample LQG on the same frame, at 0, 10 and 20 ms with 5 seeds; one job per
# learner: TD3 from scratch on the sensors, and the SAC correcting the sample LQG with a 10 % reach
# (its greedy policy is the residual learner, its abstaining one the abstaining learner):
#   python -m jaxrl_delay -m --config-name benchmark_20story_nonlinear
# The record files are the user's copy of the benchmark's (none ships): set JAXRL_DELAY_OHTORI to
# their folder (a clone also finds ../shared/data/ohtori). Each job writes
# multirun/benchmark_20story_nonlinear/<agent>/; when the multirun ends, the callback renders
# building_study.md from every finished job (python -m jaxrl_delay.analysis.building_study
# multirun/benchmark_20story_nonlinear does the same).
defaults:
  - config
  - override /experiment: benchmark_20story_nonlinear
  - override hydra/launcher: one_at_a_time  # sweeps/hydra/launcher/: joblib, n_jobs=1
  - _self_
hydra:
  sweep:
    dir: multirun/benchmark_20story_nonlinear
    subdir: ${agent.name}
  sweeper:
    params:
      +learner_part: td3,sac_sample_residual_safe  # conf/learner_part/
      train.slots: 100  # every job's budget: 100 episodes of 20 s (the learner parts' own budgets are the linear study's)
  callbacks:
    report:
      _target_: jaxrl_delay.analysis.building_study.Report
