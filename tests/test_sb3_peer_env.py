"""The SB3 peer's gymnasium env (benchmarks/numpy_peer.py's one env) equals the JAX env step for step
(skipped without gymnasium); its physics is checked in float64 by tests/test_numpy_peer.py."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="the SB3 peer's NumPy env is a gymnasium.Env (pip install -e .[sb3])")

import jax
import jax.numpy as jnp

from jaxrl_delay import EnvConfig, default_motion, make_env, make_params, preset

STEPS = 500
BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, module)
    spec.loader.exec_module(module)
    return module


sb3_peer = load("sb3_peer")


@pytest.fixture(scope="module")
def setup():
    structure = preset("paper_matched")
    config = EnvConfig(episode_steps=STEPS, d_max_steps=100)
    env = make_env(structure, config)
    params = {d: make_params(structure, default_motion(), config, delay_s=d) for d in (0.0, 0.5)}
    return env, params, jax.jit(env.step), jax.jit(env.reset)


def rollout_jax(step, reset, params, actions):
    obs, state = reset(None, params)
    out_obs, out_rew, out_trunc, out_applied = [np.asarray(obs)], [], [], []
    for a in actions:
        obs, state, reward, terminated, truncated, info = step(None, state, jnp.int32(a), params)
        assert not bool(terminated)
        out_obs.append(np.asarray(obs))
        out_rew.append(float(reward))
        out_trunc.append(bool(truncated))
        out_applied.append(float(info["force_applied"]))
    return np.stack(out_obs), np.array(out_rew), np.array(out_trunc), np.array(out_applied)


def rollout_gym(genv, actions):
    obs, info = genv.reset(seed=0)
    assert info == {}
    out_obs, out_rew, out_trunc, out_applied = [obs], [], [], []
    for a in actions:
        obs, reward, terminated, truncated, info = genv.step(int(a))
        assert terminated is False
        assert obs.dtype == np.float32 and obs.shape == (6,)
        out_obs.append(obs)
        out_rew.append(reward)
        out_trunc.append(truncated)
        out_applied.append(info["force_applied"])
    return np.stack(out_obs), np.array(out_rew), np.array(out_trunc), np.array(out_applied)


@pytest.mark.parametrize("delay_s", [0.0, 0.5])
def test_the_gymnasium_env_matches_the_jax_env(setup, delay_s):
    env, params, step, reset = setup
    genv = sb3_peer.make_peer_env(env, params[delay_s], "numpy")
    assert genv.action_space == gym.spaces.Discrete(env.n_actions)
    assert genv.observation_space.shape == (env.observation_size,) == (6,)
    assert genv.observation_space.dtype == np.float32

    actions = np.random.default_rng(1).integers(0, env.n_actions, STEPS)
    obs, rew, trunc, applied = rollout_gym(genv, actions)
    w_obs, w_rew, w_trunc, w_applied = rollout_jax(step, reset, params[delay_s], actions)
    # float32 tolerance: the JAX env runs in float32, the peer in float64 (errors relative to the peak).
    obs_peak = np.abs(w_obs).max(axis=0)
    assert np.all(np.abs(obs - w_obs) <= 1e-4 * np.abs(w_obs) + 1e-5 * obs_peak), np.abs(obs - w_obs).max(axis=0)
    np.testing.assert_allclose(rew, w_rew, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(trunc, w_trunc)
    assert trunc[-1] and not trunc[:-1].any()
    np.testing.assert_array_equal(applied, w_applied)
    assert np.abs(applied).max() > 0


def test_reset_starts_a_fresh_episode(setup):
    env, params, _, _ = setup
    genv = sb3_peer.make_peer_env(env, params[0.5], "numpy")
    with pytest.raises(RuntimeError, match="reset"):
        genv.step(0)
    actions = np.random.default_rng(2).integers(0, genv.action_space.n, STEPS)
    first = rollout_gym(genv, actions)
    second = rollout_gym(genv, actions)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a, b)


def test_make_peer_env_kinds(setup):
    env, params, _, _ = setup
    assert isinstance(sb3_peer.make_peer_env(env, params[0.5], "numpy"), sb3_peer.NumpyStructuralEnv)
    assert sb3_peer.make_peer_env(env, params[0.5], "jax_adapter").observation_space.shape == (6,)
    with pytest.raises(ValueError, match="env_kind"):
        sb3_peer.make_peer_env(env, params[0.5], "torch")
    with pytest.raises(ValueError, match="ONE env"):
        sb3_peer.NumpyStructuralEnv(jax.tree.map(lambda x: jnp.stack([x, x]), params[0.5]))


def test_sb3_timings_skip_with_a_message_without_stable_baselines3(setup, monkeypatch):
    env, params, _, _ = setup
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # an import of it raises ImportError
    assert "stable-baselines3" in sb3_peer.bench_sb3(env, params[0.5], 10, 10)["skipped"]
    skipped = sb3_peer.bench_env_only(env, params[0.5], 10, "numpy", through_vecenv=True)["skipped"]
    assert "stable-baselines3" in skipped
