"""benchmarks/sb3_peer.py's NumPy copy of the env equals the JAX env step for step (skipped without gymnasium)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="the SB3 peer's NumPy env is a gymnasium.Env (pip install -e .[sb3])")

import jax
import jax.numpy as jnp

from jaxrl_delay.envs.structural import EnvConfig, make_env, make_params
from jaxrl_delay.physics.ground_motion import default_motion
from jaxrl_delay.physics.structure import preset

STEPS = 500
PEER_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "sb3_peer.py"


def _load_peer():
    spec = importlib.util.spec_from_file_location("sb3_peer", PEER_PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("sb3_peer", module)
    spec.loader.exec_module(module)
    return module


peer = _load_peer()


@pytest.fixture(scope="module")
def setup():
    structure = preset("paper_matched")
    config = EnvConfig(episode_steps=STEPS, d_max_steps=100)
    env = make_env(structure, config)
    motion = default_motion()
    params = {d: make_params(structure, motion, config, delay_s=d) for d in (0.0, 0.5)}
    step = jax.jit(env.step)
    reset = jax.jit(env.reset)
    return env, params, step, reset


def _rollout_jax(env, params, step, reset, actions):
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


def _rollout_peer(penv, actions):
    obs, info = penv.reset(seed=0)
    assert info == {}
    out_obs, out_rew, out_trunc, out_applied = [obs], [], [], []
    for a in actions:
        obs, reward, terminated, truncated, info = penv.step(int(a))
        assert terminated is False
        assert obs.dtype == np.float32 and obs.shape == (6,)
        out_obs.append(obs)
        out_rew.append(reward)
        out_trunc.append(truncated)
        out_applied.append(info["force_applied"])
    return np.stack(out_obs), np.array(out_rew), np.array(out_trunc), np.array(out_applied)


@pytest.mark.parametrize("impl", ["scalar", "numpy"])
@pytest.mark.parametrize("delay_s", [0.0, 0.5])
def test_numpy_copy_matches_the_jax_env(setup, delay_s, impl):
    env, params, step, reset = setup
    p = params[delay_s]
    hp = peer.host_params(p)
    assert hp.episode_steps == STEPS and hp.delay == round(delay_s / 0.01) and hp.n_dof == 1
    penv = peer.NumpyStructuralEnv(hp, impl=impl)
    assert penv.impl == impl
    assert penv.action_space == gym.spaces.Discrete(env.n_actions)
    assert penv.observation_space.shape == (env.observation_size,) == (6,)
    assert penv.observation_space.dtype == np.float32

    actions = np.random.default_rng(1).integers(0, env.n_actions, STEPS)
    want = _rollout_jax(env, p, step, reset, actions)
    got = _rollout_peer(penv, actions)
    obs, rew, trunc, applied = got
    w_obs, w_rew, w_trunc, w_applied = want
    # float32 tolerance: the JAX env runs in float32, the copy in float64 (errors relative to the peak).
    obs_peak = np.abs(w_obs).max(axis=0)
    assert np.all(np.abs(obs - w_obs) <= 1e-4 * np.abs(w_obs) + 1e-5 * obs_peak), np.abs(obs - w_obs).max(axis=0)
    np.testing.assert_allclose(rew, w_rew, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(trunc, w_trunc)
    assert trunc[-1] and not trunc[:-1].any()
    np.testing.assert_array_equal(applied, w_applied)
    # The delay line: zero force for the first `delay` steps, then the commands in order.
    d = hp.delay
    levels = hp.force_levels
    np.testing.assert_array_equal(applied[:d], 0.0)
    np.testing.assert_array_equal(applied[d:], levels[actions[: STEPS - d]])
    # A controlled episode really differs from the uncontrolled response (the force matters).
    assert np.abs(applied).max() > 0


def test_reset_starts_a_fresh_episode(setup):
    _, params, _, _ = setup
    penv = peer.NumpyStructuralEnv(peer.host_params(params[0.5]))
    assert penv.impl == "scalar"
    with pytest.raises(RuntimeError):
        penv.step(0)
    actions = np.random.default_rng(2).integers(0, penv.action_space.n, STEPS)
    first = _rollout_peer(penv, actions)
    second = _rollout_peer(penv, actions)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a, b)


def test_make_peer_env_kinds(setup):
    _, params, _, _ = setup
    hp = peer.host_params(params[0.5])
    assert isinstance(peer.make_peer_env(hp, "numpy"), peer.NumpyStructuralEnv)
    genv = peer.make_peer_env(hp, "jax_adapter")
    assert genv.observation_space.shape == (6,)
    with pytest.raises(ValueError):
        peer.make_peer_env(hp, "torch")
