"""The learner a config names: DQN (discrete actions), TD3, SAC and BPQL (continuous actions).

Each follows :class:`jaxrl_delay.learn.contract.Learner`; which one runs is the type of the
agent's config, so the trainer and the targets never branch on it.
"""

from __future__ import annotations

from ..envs.contract import HasDelayFreeState, action_dim_of
from .bpql import BPQLConfig, BPQLLearner
from .contract import Learner
from .dqn import DQNConfig
from .dqn_learner import DQNLearner
from .sac import SACConfig, SACLearner
from .td3 import TD3Config, TD3Learner

CONTINUOUS = {TD3Config: TD3Learner, SACConfig: SACLearner, BPQLConfig: BPQLLearner}
NAMES = {DQNConfig: "dqn", TD3Config: "td3", SACConfig: "sac", BPQLConfig: "bpql"}


def name_of(config) -> str:
    """The learner's short name (``dqn``, ``td3``, ``sac``), as the results table writes it."""
    return NAMES[type(config)]


def make_learner(spec) -> Learner:
    """The learner for a :class:`jaxrl_delay.learn.trainer.TrainSpec`, refusing a learner whose
    actions the env does not take."""
    config, env = spec.agent, spec.env
    dim = action_dim_of(env)
    if type(config) is DQNConfig:
        if dim:
            raise ValueError(f"agent: DQN picks one of n discrete actions; {type(env).__name__} takes continuous "
                             f"actions (action_dim={dim}): use a continuous learner (agent=td3 or agent=sac)")
        return DQNLearner(config, int(env.n_actions), spec.make_update())
    kind = CONTINUOUS.get(type(config))
    if kind is None:
        raise TypeError(f"agent: no learner takes a {type(config).__name__}; one of {sorted(t.__name__ for t in NAMES)}")
    if not dim:
        raise ValueError(f"agent: {name_of(config)} needs continuous actions; {type(env).__name__} is discrete "
                         "(for the structural env set env.action=continuous)")
    if spec.command_window is not None:
        raise ValueError("env: a command window rebuilds discrete commands from their indices; "
                         f"{name_of(config)} stores whole observations (store_commands=False)")
    if type(config) is BPQLConfig:
        return _bpql(config, env, dim)
    return kind(config, dim)


def _bpql(config: BPQLConfig, env, dim: int) -> BPQLLearner:
    if not isinstance(env, HasDelayFreeState):
        raise ValueError(f"agent: bpql's critic learns on the delay-free state; {type(env).__name__} does not say "
                         "which observation entries hold it (delay_free_size, delay_of)")
    size = int(env.delay_free_size)
    if not 0 < size < env.observation_size:
        raise ValueError(f"agent.observe: bpql's actor acts on the augmented state (the actions in flight appended: "
                         f"agent.observe=pending); the observation holds only the delay-free state ({size} entries)")
    return BPQLLearner(config, dim, delay_free_size=size, delay_of=env.delay_of)
