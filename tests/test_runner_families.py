"""The experiment contract: families are found by the type of the env config, and the runner's
stages name no family."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from jaxrl_delay.run import families
from jaxrl_delay.run.config import BuildingEnvConf, ConfigError, EnvConf, GymnaxEnvConf

RUN = Path(__file__).resolve().parents[1] / "jaxrl_delay" / "run"


@dataclasses.dataclass
class _Cfg:
    env: object


def test_each_env_config_type_has_its_family():
    assert families.FAMILIES[EnvConf].__module__.endswith("structural_experiment")
    assert families.FAMILIES[BuildingEnvConf].__module__.endswith("building_experiment")
    assert families.FAMILIES[GymnaxEnvConf].__module__.endswith("gymnax_experiment")


def test_a_registered_family_is_found_by_its_env_config_type_and_its_subclasses(monkeypatch):
    class MyEnvConf:
        pass

    class Derived(MyEnvConf):
        pass

    monkeypatch.setattr(families, "FAMILIES", dict(families.FAMILIES))
    families.register_family(MyEnvConf, lambda cfg: ("built", cfg))
    cfg = _Cfg(Derived())
    assert families.build_experiment(cfg) == ("built", cfg)


def test_an_env_config_of_no_family_is_refused_by_name():
    class Unknown:
        pass

    with pytest.raises(ConfigError, match="env: no experiment family takes a Unknown"):
        families.build_experiment(_Cfg(Unknown()))


@pytest.mark.parametrize("name", ["runner.py", "outputs.py"])
def test_the_runner_names_no_family_and_no_residual_flag(name):
    source = (RUN / name).read_text()
    assert not re.search(r"kind ==|kind !=|residual_on", source)
