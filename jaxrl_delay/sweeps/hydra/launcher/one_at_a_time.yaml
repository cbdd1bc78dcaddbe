# The studies' launcher on one machine: joblib, one job at a time (one job already uses every core,
# and each part's report shows its measured wall time). Raise it with hydra.launcher.n_jobs=N. It is
# a launcher option, not a key in sweeps/<study>.yaml, so that hydra/launcher=submitit_slurm
# replaces it whole (SlurmQueueConf has no n_jobs).
defaults:
  - joblib
n_jobs: 1
