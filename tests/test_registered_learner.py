"""A learner that lives here, in tests/, registered through the public registry only.

:class:`ConstantLearner` commands one fixed action on the env's [-1, 1] scale and never learns.
Registering it is its module (this one), its structured config (:class:`ConstantConfig`) and one
:func:`jaxrl_delay.register` line; no package file names it. The trainer then runs
it, and the app trains it with ``agent=constant``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest
from _probes import ConstantRewardEnv
from flax import struct

import jaxrl_delay as jd
from jaxrl_delay.learn import registry, targets
from jaxrl_delay.learn.contract import CanAbstain, Learner
from jaxrl_delay.learn.trainer import RunParams, TrainSpec, make_batched

ACTION = 0.5  # the constant command, on the env's [-1, 1] scale


@dataclasses.dataclass(frozen=True)
class ConstantConfig:
    """action: the command on the env's [-1, 1] scale. The rest are what the trainer reads; with
    no updates (``updates_per_step`` 0) the replay only needs to exist."""

    action: float = ACTION
    gamma: float = 0.99
    batch_size: int = 1
    train_every: int = 1
    updates_per_step: int = 0
    learning_starts_episodes: int = 1
    buffer_transitions: int = 1000


@struct.dataclass
class ConstantState:
    params: dict


@dataclasses.dataclass(frozen=True)
class ConstantLearner:
    config: ConstantConfig
    action_dim: int

    def init_params(self, key, obs_size: int) -> dict:
        return {"action": jnp.float32(self.config.action)}

    def init(self, key, obs_size: int) -> ConstantState:
        return ConstantState(params=self.init_params(key, obs_size))

    def explore_inputs(self, key_of, slot, n_slots: int, shape: tuple):
        return jnp.zeros(shape, jnp.float32)

    def schedule(self, slot, n_slots: int) -> dict:
        return {}

    def act(self, live: ConstantState, obs, explore, schedule: dict):
        return self.greedy(live.params, obs)

    def begin(self, state, buf, window_values, run, learn: bool):
        return state, None

    def update(self, live, tables, buf, index, key, number):
        return live, jnp.float32(0.0), jnp.float32(0.0)

    def end(self, state, live, slot):
        return live

    def greedy(self, params, obs):
        return jnp.full((self.action_dim,), params["action"], jnp.float32)


@dataclasses.dataclass(frozen=True)
class ActionRewardEnv:
    """A continuous probe: the reward is the action taken, so a run's mean reward is its action."""

    episode_steps: int = 8
    action_dim: int = 1
    observation_size: int = 1

    def reset(self, key, params):
        return jnp.ones((1,), jnp.float32), jnp.zeros((), jnp.int32)

    def step(self, key, state, action, params):
        t = state + 1
        return jnp.ones((1,), jnp.float32), t, action[0], jnp.zeros((), bool), t >= self.episode_steps, {}


def make_constant(config: ConstantConfig, spec) -> ConstantLearner:
    return ConstantLearner(config, spec.env.action_dim)


jd.register("constant", ConstantConfig, make_constant)  # the one line that adds it


def test_the_registry_finds_it_by_name_and_by_config():
    entry = registry.entry("constant")
    assert entry.config_type is ConstantConfig and entry.continuous
    assert registry.name_of(ConstantConfig()) == "constant" and "constant" in registry.names()
    assert registry.entry_of(ConstantConfig()) is entry
    seen = []
    registry.on_register(seen.append)
    assert [e.name for e in seen] == list(registry.names())  # every entry so far, at once
    registry.on_register(seen.append)  # given again: each entry still reaches it once
    assert registry.register("constant", ConstantConfig, make_constant) is entry  # the same line again: no change
    assert len(seen) == len(registry.names())


def test_the_registry_refuses_clashes_and_unknown_names():
    @dataclasses.dataclass(frozen=True)
    class Other:
        gamma: float = 0.9

    with pytest.raises(ValueError, match="'constant'.*clashes"):
        registry.register("constant", Other, make_constant)
    with pytest.raises(ValueError, match="'td3'"):
        registry.register("another", registry.entry("td3").config_type, make_constant)
    with pytest.raises(ValueError, match="agent.learner: no learner named 'nope'"):
        registry.entry("nope")
    with pytest.raises(TypeError, match="no learner takes a Other"):
        registry.entry_of(Other())
    assert "another" not in registry.names()


def test_it_follows_the_contract_and_lacks_abstention():
    learner = TrainSpec(env=ActionRewardEnv(), agent=ConstantConfig(), n_episodes=2).learner
    assert isinstance(learner, ConstantLearner) and isinstance(learner, Learner)
    assert not isinstance(learner, CanAbstain)


def test_the_trainer_runs_it_and_refuses_a_discrete_env():
    with pytest.raises(ValueError, match="agent: constant needs continuous actions"):
        TrainSpec(env=ConstantRewardEnv(episode_steps=4), agent=ConstantConfig(), n_episodes=1)
    spec = TrainSpec(env=ActionRewardEnv(), agent=ConstantConfig(), n_episodes=3)
    init, chunk = make_batched(spec, jax.local_devices()[:1])
    runs = RunParams(env=jnp.zeros((2,)), target=targets.stack([targets.one_step(0.99, 1)] * 2),
                     seed=jnp.arange(2, dtype=jnp.uint32))
    states, metrics = chunk(init(runs), runs, 0, 3)
    assert np.all(np.asarray(metrics["mean_reward"]) == np.float32(ACTION))  # every step took ACTION
    assert np.all(np.isnan(np.asarray(metrics["loss"])))  # and it never updated


def test_the_app_trains_it_with_agent_constant(hydra_compose, tmp_path):
    """``agent=constant`` on the continuous structural env: every step commands ACTION times the
    force cap, so the final policy's peak force is exactly that."""
    from conftest import run_in_folder

    cfg = hydra_compose(["experiment=smoke", "agent=constant", "env.action=continuous", "grid.seeds=[0]",
                         "grid.delays=[0.0]", "train.slots=2", "train.chunk_slots=2", "eval.every_slots=2",
                         "eval.lqr=false", "eval.bounds=false"])
    assert str(cfg.agent.learner) == "constant"
    run_in_folder(cfg, tmp_path)
    table = pd.read_csv(tmp_path / "run" / "results.csv")
    rows = table[(table.learner == "constant") & (table.policy == "final") & (table.metric == "peak_force")]
    assert len(rows) and np.allclose(rows.value, ACTION * cfg.env.force_max, rtol=1e-6)
