# The 20-story study (experiment=benchmark_20story): TD3 on the sensors, TD3 correcting the LQG and
# the abstaining TD3, each at 0, 10, 20 and 50 ms with 5 seeds, one job per learner:
#   python -m jaxrl_delay -m --config-name benchmark_20story
# Each job writes multirun/benchmark_20story/<agent>/ (its J tables in results.md, its drift profile);
# when the multirun ends, the callback renders building_study.md from every finished job
# (python -m jaxrl_delay.analysis.building_study multirun/benchmark_20story does the same).
# The abstaining SAC correcting the LQG is a fourth job in the same folder (docs/findings.md):
#   ... --config-name benchmark_20story +learner_part=td3_abstaining agent=sac residual=lqg \
#       agent.name=sac_lqg_residual_safe 'abstain.validation_intensities=[0.5,1.0,1.5]' train.slots=300 \
#       env.correction_scale=0.1 'env.reward_weights=[1.0,0.0]'
defaults:
  - config
  - override /experiment: benchmark_20story
  - override hydra/launcher: one_at_a_time  # sweeps/hydra/launcher/: joblib, n_jobs=1
  - _self_
hydra:
  sweep:
    dir: multirun/benchmark_20story
    subdir: ${agent.name}
  sweeper:
    params:
      +learner_part: td3,td3_lqg_residual,td3_abstaining  # conf/learner_part/
  callbacks:
    report:
      _target_: jaxrl_delay.analysis.building_study.Report
