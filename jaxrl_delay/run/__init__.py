"""Running experiments: the config schema, building the run grid, the runner's stages, evaluation,
checkpoints, experiment tracking and the command line. Knows nothing of analysis: it writes
results, and :mod:`jaxrl_delay.analysis` turns them into tables and figures."""
