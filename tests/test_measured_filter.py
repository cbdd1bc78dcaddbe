"""The reward response filter measured from an env (perturb one action, envelope of |delta r|)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrl_delay.envs.measured_filter import measured_filter, reward_differences
from jaxrl_delay.envs.response_filter import build_filter
from jaxrl_delay.envs.structural import EnvConfig, make_env, make_params
from jaxrl_delay.physics.ground_motion import default_motion
from jaxrl_delay.physics.presets import preset


@pytest.mark.parametrize("delay", [0, 30])
def test_it_reproduces_the_papers_impulse_probe_on_the_structural_env(delay):
    """Reward -|u| / u_max from rest, no ground motion, one command: |delta r| is |u| / u_max, so the
    measured filter is the impulse-probe filter (the probe's unit force scaled to 10 kN: the
    structure is linear, and float32 rewards resolve it)."""
    structure = preset("paper_matched")
    config = EnvConfig(episode_steps=2000, d_max_steps=50, reward_weights=(1.0, 0.0, 0.0), force_penalty=0.0)
    env = make_env(structure, config)
    params = make_params(structure, default_motion(), config, delay_s=delay * config.control_dt)
    reference = build_filter(env, params)
    probe = params.replace(ground_windows=jnp.zeros_like(params.ground_windows),
                           force_levels=jnp.asarray([0.0, 10e3], params.force_levels.dtype))
    horizon = reference.length + 20
    measured = measured_filter(env, probe, jax.random.PRNGKey(0), perturbed_action=1, first_action=0, later_action=0,
                               n_states=1, spacing=1, horizon=horizon)
    assert measured.length == reference.length and measured.start_index == reference.start_index == delay
    assert measured.peak_index == reference.peak_index
    np.testing.assert_allclose(measured.weights, reference.weights, rtol=2e-4, atol=2e-5)


def test_common_random_numbers_cancel_the_noise():
    """A random env (a fresh cue from every step key; +1 if the action matches it, else -1): the two
    first actions differ by exactly 2 in reward, and every later step shares its keys and actions,
    so the differences are exactly 0 after the first step."""
    from _probes import KeyedCueEnv

    env = KeyedCueEnv()
    diffs = jax.jit(lambda k: reward_differences(env, None, k, n_states=6, horizon=5, perturbed_action=1,
                                                 first_action=0, spacing=3))(jax.random.PRNGKey(1))
    np.testing.assert_array_equal(np.asarray(diffs), np.tile([2.0, 0, 0, 0, 0], (6, 1)))


def test_on_delayed_cartpole_the_filter_starts_later():
    gymnax = pytest.importorskip("gymnax", reason="gymnax is not installed (pip install -e '.[gymnax]')")
    import jaxrl_delay as jd

    env, params = gymnax.make("CartPole-v1")
    wrapper = jd.DelayedAction(env, 10, noop_action=0)
    starts = {}
    for d in (0, 5):
        task = jd.GymnaxTask(wrapper, wrapper.params(d, params))
        f = measured_filter(task, wrapper.params(d, params), jax.random.PRNGKey(0), perturbed_action=1, horizon=300,
                            n_states=64)
        assert 1 < f.length < 300 and np.all(np.isfinite(f.weights)) and f.weights.max() == 1.0
        starts[d] = f.start_index
    assert starts[5] >= starts[0] + 4  # an action's effect on the reward waits for the delay
