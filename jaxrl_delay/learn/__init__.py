"""Learners: targets as data, the episode replay, the learners behind one contract and registry
(DQN, TD3, SAC, BPQL) and the one trainer. Knows environments only through the contract in
:mod:`jaxrl_delay.envs.contract`, never structures."""
