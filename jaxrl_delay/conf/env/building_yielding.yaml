# The benchmark's 20-story frame with yielding members (jaxrl_delay/envs/yielding.py): 474 plastic
# hinges, Newmark at 0.005 s, two steps per 0.01 s control step; the benchmark's 25 devices (1000 kN
# each), one continuous action per device, delayed by grid.delays (seconds, whole control steps).
# Training: a fresh synthetic motion every episode (ground_motion=synthetic); the benchmark's ten
# cases on its own record files (env.records; none ships: set JAXRL_DELAY_OHTORI to your copy, a
# clone also finds ../shared/data/ohtori) are held out and scored at the end by J1-J17 (J7-J10 the
# yielding frame's) beside the sample controller on the same frame. residual=sample_lqg corrects it.
# Every key and its default: jaxrl_delay/run/config.py (YieldingEnvConf).
defaults:
  - building_yielding_schema
  - _self_
