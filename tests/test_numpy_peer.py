"""benchmarks/numpy_peer.py re-implements the structural env's step; in float64 it follows the JAX env
step for step, for one env (Python floats) and for a batch with a delay per env (NumPy lanes)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrl_delay import EnvConfig, default_motion, make_env, make_params, preset, shear_building, stack_params

STEPS = 400
DELAYS_S = (0.0, 0.01, 0.5, 2.0)
PEER_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "numpy_peer.py"


def load_peer():
    spec = importlib.util.spec_from_file_location("numpy_peer", PEER_PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("numpy_peer", module)
    spec.loader.exec_module(module)
    return module


peer = load_peer()


def env_rollout(env, params, actions):
    """The JAX env from reset, ``actions`` (T, n) over a batch of params: per-step obs, reward,
    truncated, applied force and state, plus the first observation."""
    step = jax.vmap(env.step, in_axes=(None, 0, 0, 0))

    @jax.jit
    def run(actions, p):
        obs0, state = jax.vmap(env.reset, in_axes=(None, 0))(None, p)

        def body(state, a):
            obs, state, reward, terminated, truncated, info = step(None, state, a, p)
            return state, dict(obs=obs, reward=reward, truncated=truncated, terminated=terminated,
                               applied=info["force_applied"], x=state.x)

        return obs0, jax.lax.scan(body, state, actions)[1]

    obs0, out = run(jnp.asarray(actions), params)
    return np.asarray(obs0), {k: np.asarray(v) for k, v in out.items()}


@pytest.fixture(scope="module", params=["paper_matched", "shear_3story"])
def float64_case(request):
    """A structure, the JAX env's float64 trajectory over random actions, its params and actions."""
    if request.param == "shear_3story":
        structure = shear_building([2000.0] * 3, [8e6] * 3, monitored_floor=1)
    else:
        structure = preset(request.param)
    config = EnvConfig(episode_steps=STEPS, d_max_steps=250)
    env = make_env(structure, config)
    actions = np.random.default_rng(7).integers(0, env.n_actions, (STEPS, len(DELAYS_S)))
    with jax.enable_x64(True):
        per_env = [make_params(structure, default_motion(), config, d, dtype=jnp.float64) for d in DELAYS_S]
        params = stack_params(per_env)
        assert params.phi.dtype == jnp.float64
        obs0, want = env_rollout(env, params, actions)
        host = jax.tree.map(np.asarray, params)
        singles = [jax.tree.map(np.asarray, p) for p in per_env]
    return structure, env, host, singles, actions, obs0, want


def assert_close(got, want, what):
    scale = np.abs(want).max()
    assert scale > 0, what
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * scale, err_msg=what)


def test_one_env_follows_the_env_in_float64(float64_case):
    _, _, _, singles, actions, obs0, want = float64_case
    for i, params in enumerate(singles):
        p = peer.NumpyPeer(params)
        assert not p.batched and p.delay == round(DELAYS_S[i] / 0.01)
        first = p.reset()
        assert first.dtype == np.float32 and first.shape == (6,)
        np.testing.assert_allclose(first, obs0[i], rtol=1e-6, atol=1e-7)
        got = p.rollout(actions[:, i].tolist(), record=True)
        for key in ("reward", "applied", "x"):
            assert_close(got[key], want[key][:, i], f"{key}, delay {DELAYS_S[i]} s")
        # The observation is float32, as the env's default dtype gives it.
        np.testing.assert_allclose(got["obs"], want["obs"][:, i], rtol=1e-6, atol=1e-7 * np.abs(want["obs"]).max())


def test_a_batch_with_a_delay_per_env_follows_the_env_in_float64(float64_case):
    _, _, host, _, actions, obs0, want = float64_case
    p = peer.NumpyPeer(host, dtype=np.float64)
    assert p.batched and p.n_envs == len(DELAYS_S)
    np.testing.assert_allclose(p.reset(), obs0, rtol=1e-12, atol=1e-15)
    got = p.rollout(actions, record=True)
    for key in ("obs", "reward", "applied", "x"):
        assert_close(got[key], want[key], key)
    # Each delay is what the check is about: the force arrives exactly `delay` steps late.
    for i, d in enumerate(p.delay):
        np.testing.assert_array_equal(got["applied"][:d, i], 0.0)
        np.testing.assert_array_equal(got["applied"][d:, i], host.force_levels[i][actions[: STEPS - d, i]])
    assert np.all(np.abs(got["applied"]).max(axis=0) > 0)
    reward_sum, obs_sum = p.rollout(actions)
    np.testing.assert_allclose(reward_sum, got["reward"].sum(axis=0), rtol=1e-12)
    np.testing.assert_allclose(obs_sum, got["obs"].sum(axis=0), rtol=1e-12)


def test_truncation_after_the_episode(float64_case):
    _, _, _, singles, actions, _, want = float64_case
    assert not want["terminated"].any() and want["truncated"][-1].all() and not want["truncated"][:-1].any()
    p = peer.NumpyPeer(singles[1])
    p.reset()
    truncated = [p.step(int(a))[2] for a in actions[:, 1]]
    assert truncated[-1] and not any(truncated[:-1])


def test_float32_batch_stays_float32(float64_case):
    _, _, host, _, actions, _, want = float64_case
    p = peer.NumpyPeer(host, dtype=np.float32)
    got = p.rollout(actions, record=True)
    assert got["obs"].dtype == got["reward"].dtype == np.float32
    np.testing.assert_allclose(got["reward"], want["reward"], rtol=1e-4, atol=1e-4 * np.abs(want["reward"]).max())
