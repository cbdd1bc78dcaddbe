"""The env families, each registered by the type of its env config (the ``env`` group's schema).

``build_experiment(cfg)`` looks up ``type(cfg.env)`` (or a base class of it) and calls the family's
``build(cfg) -> Experiment`` (:class:`jaxrl_delay.run.contract.Experiment`). A new family
registers its own env config class with :func:`register_family`; the runner needs no change.
"""

from __future__ import annotations

from typing import Callable

from . import building_experiment, gymnax_experiment, structural_experiment
from .config import BuildingEnvConf, ConfigError, EnvConf, GymnaxEnvConf
from .contract import Experiment

FAMILIES: dict[type, Callable[..., Experiment]] = {
    EnvConf: structural_experiment.build,
    BuildingEnvConf: building_experiment.build,
    GymnaxEnvConf: gymnax_experiment.build,
}


def register_family(env_conf: type, build: Callable[..., Experiment]) -> None:
    """Run every config whose ``env`` is an ``env_conf`` through ``build(cfg) -> Experiment``."""
    FAMILIES[env_conf] = build


def build_experiment(cfg) -> Experiment:
    """The experiment of ``cfg``, built by its env config's family; every check happens here,
    before any compile."""
    for conf_type in type(cfg.env).__mro__:
        if conf_type in FAMILIES:
            return FAMILIES[conf_type](cfg)
    known = ", ".join(t.__name__ for t in FAMILIES)
    raise ConfigError(f"env: no experiment family takes a {type(cfg.env).__name__} (registered: {known})")
