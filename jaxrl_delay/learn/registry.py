"""The learners a config can name: one line each, :func:`register` ``(name, config type, make)``.

A learner is its module (a class that follows :class:`jaxrl_delay.learn.contract.Learner`), its
structured config (a frozen dataclass in that module, a default for every field) and one
:func:`register` line. The line may be in this module (the built-in learners, at its end) or in
a user's own code, before the app composes its config: the app's ``agent`` group offers every
registered learner (:func:`on_register`), so ``agent=<name>`` trains it. Which learner runs is the
type of the agent's config, so the trainer and the targets never branch on it.

``make(config, spec)`` builds the learner for a :class:`jaxrl_delay.learn.trainer.TrainSpec`
(its env, slot length, replay capacity and stored observation size; not ``spec.learner``, which
is what ``make`` returns). It runs once per TrainSpec.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

from ..envs.contract import HasDelayFreeState, action_dim_of
from . import dqn_learner
from .bpql import BPQLConfig, BPQLLearner
from .contract import Learner
from .dqn import DQNConfig
from .sac import SACConfig, SACLearner
from .td3 import TD3Config, TD3Learner


@dataclasses.dataclass(frozen=True)
class LearnerEntry:
    """One registered learner. ``name``: what ``agent.learner`` (and ``agent=<name>``) says and the
    results table's ``learner`` column; ``config_type``: its structured config; ``make(config,
    spec) -> Learner``; ``continuous``: whether it takes continuous actions (else discrete)."""

    name: str
    config_type: type
    make: Callable
    continuous: bool = True


_ENTRIES: dict[str, LearnerEntry] = {}
_LISTENERS: list[Callable] = []


def register(name: str, config_type: type, make: Callable, *, continuous: bool = True) -> LearnerEntry:
    """Add a learner (see the module docstring). The same name and config type again replace the
    entry (the same line again changes nothing); a name or a config type that another entry holds
    is refused."""
    if not name.isidentifier():
        raise ValueError(f"register: a learner's name must be an identifier (it is a config name), got {name!r}")
    if not (dataclasses.is_dataclass(config_type) and isinstance(config_type, type)):
        raise TypeError(f"register: {name}'s config type must be a dataclass, got {config_type!r}")
    for other in _ENTRIES.values():
        if (other.name == name) != (other.config_type is config_type):
            raise ValueError(f"register: {name!r} ({config_type.__name__}) clashes with the registered "
                             f"{other.name!r} ({other.config_type.__name__})")
    entry = LearnerEntry(name, config_type, make, bool(continuous))
    if _ENTRIES.get(name) == entry:
        return _ENTRIES[name]  # the same line run again (a module imported twice): nothing changes
    _ENTRIES[name] = entry
    for listener in _LISTENERS:
        listener(entry)
    return entry


def on_register(callback: Callable) -> None:
    """Call ``callback(entry)`` for every learner registered so far and for every later one. A
    callback given again is not called again: each entry reaches it once."""
    if callback in _LISTENERS:
        return
    _LISTENERS.append(callback)
    for entry in entries():
        callback(entry)


def entries() -> tuple[LearnerEntry, ...]:
    """Every registered learner, in the order of registration."""
    return tuple(_ENTRIES.values())


def names() -> tuple[str, ...]:
    return tuple(_ENTRIES)


def entry(name: str) -> LearnerEntry:
    """The learner registered as ``name``."""
    if name not in _ENTRIES:
        raise ValueError(f"agent.learner: no learner named {name!r}; one of {sorted(_ENTRIES)}")
    return _ENTRIES[name]


def entry_of(config) -> LearnerEntry:
    """The learner whose config type ``config`` is (exactly: a subclass is another learner)."""
    for candidate in _ENTRIES.values():
        if type(config) is candidate.config_type:
            return candidate
    raise TypeError(f"agent: no learner takes a {type(config).__name__}; one of "
                    f"{sorted(e.config_type.__name__ for e in _ENTRIES.values())}")


def name_of(config) -> str:
    """The learner's short name (``dqn``, ``td3``, ``sac``, ...), as the results table writes it."""
    return entry_of(config).name


def make_learner(spec) -> Learner:
    """The learner for a :class:`jaxrl_delay.learn.trainer.TrainSpec`, refusing a learner whose
    actions the env does not take."""
    found, env = entry_of(spec.agent), spec.env
    dim = action_dim_of(env)
    if not found.continuous and dim:
        raise ValueError(f"agent: {found.name} picks one of n discrete actions; {type(env).__name__} takes "
                         f"continuous actions (action_dim={dim}): use a continuous learner (agent=td3 or agent=sac)")
    if found.continuous and not dim:
        raise ValueError(f"agent: {found.name} needs continuous actions; {type(env).__name__} is discrete "
                         "(for the structural env set env.action=continuous)")
    if found.continuous and spec.command_window is not None:
        raise ValueError("env: a command window rebuilds discrete commands from their indices; "
                         f"{found.name} stores whole observations (store_commands=False)")
    return found.make(spec.agent, spec)


def _actor_critic(kind):
    return lambda config, spec: kind(config, action_dim_of(spec.env))


def _bpql(config: BPQLConfig, spec) -> BPQLLearner:
    env = spec.env
    if not isinstance(env, HasDelayFreeState):
        raise ValueError(f"agent: bpql's critic learns on the delay-free state; {type(env).__name__} does not say "
                         "which observation entries hold it (delay_free_size, delay_of)")
    size = int(env.delay_free_size)
    if not 0 < size < env.observation_size:
        raise ValueError(f"observe: bpql's actor acts on the augmented state (the actions in flight appended: "
                         f"observe=pending); the observation holds only the delay-free state ({size} entries)")
    return BPQLLearner(config, action_dim_of(env), delay_free_size=size, delay_of=env.delay_of)


register("dqn", DQNConfig, dqn_learner.make, continuous=False)
register("td3", TD3Config, _actor_critic(TD3Learner))
register("sac", SACConfig, _actor_critic(SACLearner))
register("bpql", BPQLConfig, _bpql)
