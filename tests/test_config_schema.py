"""The Hydra schema mirrors the library's config dataclasses: same fields, same defaults.

The schema (``config.AgentConf``/``EnvConf``) repeats the defaults of ``dqn.DQNConfig`` and
``env.EnvConfig`` because Hydra needs plain lists and Optional fields where the library uses
tuples and derived values; this test keeps the two from drifting apart.
"""

import dataclasses

import pytest

from jaxrl_delay.envs import structural as env
from jaxrl_delay.learn import dqn
from jaxrl_delay.run import config

# Fields that differ on purpose, and why.
SCHEMA_ONLY = {"name"}  # the agent group's label (dqn, nstep, filtered, delay_aware)
LIBRARY_ONLY = {"force_levels"}  # explicit force levels; the CLI gives force_max and n_actions
DIFFERENT_DEFAULT = {"d_max_steps"}  # null in the schema: sized to the grid's longest delay


def defaults(cls) -> dict:
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


def plain(value):
    return list(value) if isinstance(value, (list, tuple)) else value


@pytest.mark.parametrize("schema, library", [(config.AgentConf, dqn.DQNConfig), (config.EnvConf, env.EnvConfig)])
def test_schema_has_the_library_fields_and_defaults(schema, library):
    ds, dl = defaults(schema), defaults(library)
    assert set(ds) - set(dl) <= SCHEMA_ONLY
    assert set(dl) - set(ds) <= LIBRARY_ONLY
    differ = {k for k in set(ds) & set(dl) if plain(ds[k]) != plain(dl[k])}
    assert differ <= DIFFERENT_DEFAULT, {k: (ds[k], dl[k]) for k in differ}
