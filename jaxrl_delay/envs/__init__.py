"""Environments as pure functions over pytrees: the env-learner contract, the delay line, the
structural-control env, its reward response probe and adapters. Knows nothing of learners."""
