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
    assert families.FAMILIES[EnvConf].build.__module__.endswith("structural_experiment")
    assert families.FAMILIES[BuildingEnvConf].build is families.FAMILIES[EnvConf].build  # one structural plant
    assert families.FAMILIES[GymnaxEnvConf].build.__module__.endswith("gymnax_experiment")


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


def test_the_records_a_config_needs_are_its_familys_to_check(monkeypatch):
    from jaxrl_delay.run import records

    class MyEnvConf:
        pass

    seen = []
    monkeypatch.setattr(families, "FAMILIES", dict(families.FAMILIES))
    families.register_family(MyEnvConf, lambda cfg: None, check_records=seen.append)
    cfg = _Cfg(MyEnvConf())
    records.check_records(cfg)
    assert seen == [cfg]
    families.register_family(MyEnvConf, lambda cfg: None)  # a family that reads no record: nothing to check
    records.check_records(cfg)
    assert seen == [cfg]
