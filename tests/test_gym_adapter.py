"""The Gymnasium adapter (an optional extra: skipped without gymnasium)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from jaxrl_delay.envs.gym_adapter import make_gym_env  # noqa: E402
from jaxrl_delay.envs.structural import EnvConfig, make_env, make_params  # noqa: E402
from jaxrl_delay.physics.ground_motion import default_motion, fit_length  # noqa: E402
from jaxrl_delay.physics.presets import preset  # noqa: E402

STEPS = 60
DELAY_STEPS = 3


@pytest.fixture(scope="module")
def setup():
    structure = preset("paper_matched")
    motion = default_motion()
    motion = fit_length(motion, int(round(2.0 / motion.dt)) + 1)
    config = EnvConfig(episode_steps=STEPS, d_max_steps=8)
    env = make_env(structure, config)
    params = make_params(structure, motion, config, delay_s=DELAY_STEPS * config.control_dt)
    return env, params


def test_spaces(setup):
    env, params = setup
    genv = make_gym_env(env, params)
    assert genv.action_space == gym.spaces.Discrete(env.n_actions)
    assert genv.observation_space.shape == (env.observation_size,)
    assert genv.observation_space.dtype == np.float32


def test_obs_and_reward_equal_the_jax_env(setup):
    env, params = setup
    genv = make_gym_env(env, params)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, env.n_actions, STEPS)
    obs, info = genv.reset(seed=0)
    want_obs, state = env.reset(None, params)
    np.testing.assert_allclose(obs, np.asarray(want_obs), rtol=1e-6, atol=1e-7)
    step = jax.jit(lambda s, a: env.step(None, s, a, params))
    for t, a in enumerate(actions):
        obs, reward, terminated, truncated, info = genv.step(int(a))
        want_obs, state, want_reward, want_term, want_trunc, want_info = step(state, jnp.int32(a))
        np.testing.assert_allclose(obs, np.asarray(want_obs), rtol=1e-6, atol=1e-7)
        assert reward == pytest.approx(float(want_reward), rel=1e-6, abs=1e-7)
        assert terminated is False and terminated == bool(want_term)
        assert truncated == bool(want_trunc) == (t == STEPS - 1)
        assert info["force_applied"] == pytest.approx(float(want_info["force_applied"]))
        assert info["force_commanded"] == pytest.approx(float(params.force_levels[a]))
    # The delay line: the first DELAY_STEPS applied forces are zero, then the commands arrive in order.
    genv.reset()
    applied = [genv.step(int(a))[4]["force_applied"] for a in actions[:10]]
    levels = np.asarray(params.force_levels)
    np.testing.assert_allclose(applied[:DELAY_STEPS], 0.0)
    np.testing.assert_allclose(applied[DELAY_STEPS:], levels[actions[: 10 - DELAY_STEPS]], rtol=1e-6)


def test_reset_restarts_the_episode(setup):
    env, params = setup
    genv = make_gym_env(env, params)
    first, _ = genv.reset(seed=1)
    for _ in range(5):
        genv.step(0)
    again, _ = genv.reset(seed=1)
    np.testing.assert_array_equal(first, again)


@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value is:UserWarning")
def test_passes_gymnasium_env_checker(setup):
    from gymnasium.utils.env_checker import check_env

    env, params = setup
    check_env(make_gym_env(env, params), skip_render_check=True)


def test_refuses_batched_params(setup):
    env, params = setup
    stacked = jax.tree.map(lambda x: jnp.stack([x, x]), params)
    with pytest.raises(ValueError, match="ONE environment"):
        make_gym_env(env, stacked)
