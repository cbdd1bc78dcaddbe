"""The structural env behind gymnax's API, and gymnax envs in the trainer."""

from __future__ import annotations

import numpy as np
import pytest

gymnax = pytest.importorskip("gymnax", reason="gymnax is not installed (pip install -e '.[gymnax]')")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import jaxrl_delay as jd  # noqa: E402
from jaxrl_delay.learn import dqn, targets  # noqa: E402
from jaxrl_delay.learn.trainer import RunParams, TrainSpec, make_batched  # noqa: E402


def test_structural_control_follows_gymnax():
    env, params = jd.make("StructuralControl-v0", episode_steps=50, d_max_steps=20, delay_s=0.1)
    assert env.action_space(params).n == 11 and env.num_actions == 11
    assert env.observation_space(params).shape == (6,)
    key = jax.random.PRNGKey(0)
    obs, state = env.reset(key, params)
    assert obs.shape == (6,)
    step = jax.jit(env.step)
    inner_state = state
    truncations = []
    for t, k in enumerate(jax.random.split(key, 60)):
        action = env.action_space(params).sample(k)
        obs, state, reward, terminated, truncated, info = step(k, state, action, params)
        ref_obs, inner_state, ref_reward, *_ = env.env.step(k, inner_state, action, params)
        if t < 49:  # before the time limit: the wrapper is the env (two compiled programs: rounding apart)
            np.testing.assert_allclose(np.asarray(obs), np.asarray(ref_obs), rtol=1e-5,
                                       atol=1e-5 * float(np.abs(np.asarray(ref_obs)).max()))
            assert float(reward) == pytest.approx(float(ref_reward), rel=1e-6)
        truncations.append(bool(truncated))
        if t == 49:
            assert bool(info["truncated"]) and not bool(terminated)
            np.testing.assert_allclose(np.asarray(info["final_observation"]), np.asarray(ref_obs), rtol=1e-5,
                                       atol=1e-5 * float(np.abs(np.asarray(ref_obs)).max()))
            assert int(state.t) == 0  # auto-reset
            inner_state = env.env.reset(None, params)[1]
    assert truncations.count(True) == 1 and truncations[49]
    # Determinism: the same keys give the same rollout.
    again = jax.jit(env.step)(key, env.reset(key, params)[1], jnp.int32(3), params)
    first = step(key, env.reset(key, params)[1], jnp.int32(3), params)
    for a, b in zip(jax.tree.leaves(first), jax.tree.leaves(again)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    with pytest.raises(ValueError, match="unknown EnvConfig fields"):
        jd.make("StructuralControl-v0", episode_stepz=5)
    with pytest.raises(ValueError, match="env_id"):
        jd.make("Structural-v9")


@pytest.mark.slow
def test_delayed_cartpole_trains_with_delays_vmapped():
    inner, inner_params = gymnax.make("CartPole-v1")
    wrapped = jd.DelayedAction(inner, d_max=5, noop_action=jnp.int32(0))
    task = jd.GymnaxTask(wrapped, wrapped.params(0, inner_params))
    assert task.episode_steps == 500 and task.n_actions == 2 and task.observation_size == 4
    delays = [0, 2, 5, 5]  # a multiple of the two host devices
    env_params = jax.tree.map(lambda *xs: jnp.stack(xs), *[wrapped.params(d, inner_params) for d in delays])
    runs = RunParams(env=env_params, target=targets.stack([targets.n_step(3, 0.99, 3)] * len(delays)),
                     seed=jnp.arange(len(delays), dtype=jnp.uint32))
    agent = dqn.DQNConfig(hidden=(32, 32), train_every=4, batch_size=32, buffer_transitions=4 * 500)
    init, chunk = make_batched(TrainSpec(env=task, agent=agent, n_episodes=4))
    states, metrics = chunk(init(runs), runs, 0, 4)
    metrics = jax.device_get(metrics)
    lengths = np.asarray(metrics["length"])
    assert lengths.shape == (4, 4) and np.all((lengths >= 1) & (lengths <= 500))
    assert np.all(lengths < 500)  # random CartPole episodes terminate early: the trainer ends them there
    np.testing.assert_array_equal(np.asarray(metrics["return"]), lengths)  # +1 per step until the pole falls
    assert np.all(np.isfinite(np.asarray(metrics["loss"])[:, 1:]))


@pytest.mark.slow
def test_the_architecture_pages_gymnax_example_runs():
    """docs/architecture.md's example, as written there (the first Python block of its gymnax section)."""
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "architecture.md").read_text()
    section = page.split("## gymnax environments", 1)[1]
    code = section.split("```python", 1)[1].split("```", 1)[0]
    scope: dict = {}
    exec(compile(code, "docs/architecture.md", "exec"), scope)
    returns, episodes = np.asarray(scope["metrics"]["return"]), np.asarray(scope["metrics"]["episodes"])
    assert returns.shape == (4, 20) and np.all(episodes >= 1)  # random CartPole ends well inside 500 steps
    assert np.all((returns >= 1) & (returns <= 500))
    assert np.all(episodes * returns <= 500 + 499)  # the episodes that ended in a segment fit in it (one began before)
