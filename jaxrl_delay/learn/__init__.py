"""Learners: targets as data, the episode replay, DQN and the one trainer. Knows environments only
through the contract in :mod:`jaxrl_delay.envs.contract`, never structures."""
