"""The env families, each registered by the type of its env config (the ``env`` group's schema).

``build_experiment(cfg)`` looks up ``type(cfg.env)`` (or a base class of it) and calls the family's
``build(cfg) -> Experiment`` (:class:`jaxrl_delay.run.contract.Experiment`); ``family_of(cfg)``
gives the whole entry, whose ``check_records(cfg)`` (or None) checks the records the config needs
before anything is built. A new family registers its own env config class with
:func:`register_family`; the runner needs no change.
"""

from __future__ import annotations

from typing import Callable, NamedTuple, Optional

from . import gymnax_experiment, structural_experiment, yielding_experiment
from .config import BuildingEnvConf, ConfigError, EnvConf, GymnaxEnvConf, YieldingEnvConf
from .config import validate as validate_structural
from .contract import Experiment


class Family(NamedTuple):
    build: Callable[..., Experiment]  # build(cfg) -> Experiment; every check happens here, before any compile
    check_records: Optional[Callable] = None  # check_records(cfg): raise RecordNotFound naming the key
    validate: Optional[Callable] = None  # validate(cfg): every check that reads no file (ConfigError naming the key)


FAMILIES: dict[type, Family] = {
    EnvConf: Family(structural_experiment.build, structural_experiment.check_records, validate_structural),
    BuildingEnvConf: Family(structural_experiment.build, structural_experiment.check_records,
                            structural_experiment.validate_building),
    YieldingEnvConf: Family(yielding_experiment.build, yielding_experiment.check_records,
                            yielding_experiment.validate_yielding),
    GymnaxEnvConf: Family(gymnax_experiment.build, None, gymnax_experiment.validate),
}


def register_family(env_conf: type, build: Callable[..., Experiment], check_records: Callable | None = None,
                    validate: Callable | None = None) -> None:
    """Run every config whose ``env`` is an ``env_conf`` through ``build(cfg) -> Experiment`` (and
    ``check_records(cfg)`` first, where given; ``validate(cfg)``: its checks that read no file)."""
    FAMILIES[env_conf] = Family(build, check_records, validate)


def family_of(cfg) -> Family:
    """The family registered for ``type(cfg.env)`` or the nearest of its base classes."""
    for conf_type in type(cfg.env).__mro__:
        if conf_type in FAMILIES:
            return FAMILIES[conf_type]
    known = ", ".join(t.__name__ for t in FAMILIES)
    raise ConfigError(f"env: no experiment family takes a {type(cfg.env).__name__} (registered: {known})")


def build_experiment(cfg) -> Experiment:
    """The experiment of ``cfg``, built by its env config's family; every check happens here,
    before any compile."""
    return family_of(cfg).build(cfg)
