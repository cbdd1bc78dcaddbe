"""The commands in flight stored as actions: the replay rebuilds the env's own observations, and
training reads the same numbers as with whole observations stored."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrl_delay.envs.structural import EnvConfig, make_env, make_params, stack_params
from jaxrl_delay.learn import dqn, replay, targets
from jaxrl_delay.learn.dqn_learner import make_update
from jaxrl_delay.learn.trainer import RunParams, TrainSpec, make_batched
from jaxrl_delay.physics.ground_motion import default_motion, fit_length
from jaxrl_delay.physics.presets import preset

STEPS, D_MAX = 48, 8
CONFIG = EnvConfig(episode_steps=STEPS, d_max_steps=D_MAX, observe_pending=True, observe_predicted=True)


@pytest.fixture(scope="module")
def setup():
    structure = preset("paper_matched")
    motion = default_motion()
    motion = fit_length(motion, int(round(STEPS * CONFIG.control_dt / motion.dt)) + 1)
    env = make_env(structure, CONFIG)
    return env, {d: make_params(structure, motion, CONFIG, delay_s=d * CONFIG.control_dt) for d in (0, 1, 3, D_MAX)}


def rollout(env, params, actions):
    obs, state = env.reset(None, params)
    observations = [obs]
    for a in actions:
        obs, state, *_ = env.step(None, state, jnp.int32(a), params)
        observations.append(obs)
    return jnp.stack(observations)


@pytest.mark.parametrize("delay", [0, 1, 3, D_MAX])
def test_the_rebuilt_observations_are_the_envs_own(setup, delay):
    env, params = setup
    window = replay.CommandWindow(*env.command_window)
    assert window.offset == 6 and window.width == D_MAX
    actions = np.random.default_rng(delay).integers(0, env.n_actions, STEPS)
    obs = rollout(env, params[delay], actions)
    stored = window.strip(obs)
    assert stored.shape == (STEPS + 1, env.observation_size - D_MAX)
    values = env.command_values(params[delay])
    np.testing.assert_array_equal(window.episode(stored, jnp.asarray(actions), *values), obs)
    # Through the replay's flat rows: two episodes in a three-slot replay.
    buf = replay.init(3, STEPS, stored.shape[1])
    other = np.random.default_rng(99).integers(0, env.n_actions, STEPS)
    obs_other = rollout(env, params[delay], other)
    zeros = jnp.zeros((STEPS,))
    idx = jnp.zeros((STEPS,), jnp.int32)
    for o, a in ((obs, actions), (obs_other, other)):
        buf = replay.add_episode(buf, window.strip(o), jnp.asarray(a), zeros, idx, zeros)
    rows = jnp.array([0, 5, STEPS, STEPS + 1 + 3, 2 * (STEPS + 1) - 1])
    expected = jnp.concatenate([obs, obs_other])[rows]
    np.testing.assert_array_equal(window.complete(replay.flat_obs(buf)[rows], rows, buf, *values), expected)


@pytest.mark.slow
def test_training_with_commands_stored_gives_the_same_numbers(setup):
    env, params = setup
    delays = [1, D_MAX]
    runs = RunParams(env=stack_params([params[d] for d in delays]),
                     target=targets.stack([targets.one_step(0.99, 1)] * 2),
                     seed=jnp.arange(2, dtype=jnp.uint32))
    agent = dqn.DQNConfig(train_every=4, batch_size=16, buffer_transitions=3 * STEPS)
    results = {}
    for store in (True, False):
        spec = TrainSpec(env=env, agent=agent, n_episodes=4, store_commands=store)
        init, chunk = make_batched(spec)
        states, metrics = chunk(init(runs), runs, 0, 4)
        results[store] = jax.device_get((states.learner, metrics))
        width = states.replay.obs.shape[-1]
        assert width == (env.observation_size - D_MAX if store else env.observation_size)
    for a, b in zip(jax.tree.leaves(results[True]), jax.tree.leaves(results[False])):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert np.all(np.isfinite(np.asarray(results[True][1]["loss"])[:, 1:]))


@pytest.mark.parametrize("precompute", [True, False])
@pytest.mark.parametrize("pack_obs", [True, False])
@pytest.mark.parametrize("double", [False, True])
def test_every_update_reads_the_same_observations(setup, precompute, pack_obs, double):
    """One update from a replay of stored commands equals the one from whole observations, for every
    target and observation source."""
    env, params = setup
    p = params[3]
    agent = dqn.DQNConfig(batch_size=16, buffer_transitions=3 * STEPS, double=double)
    rng = np.random.default_rng(0)
    episodes = []
    for _ in range(2):
        actions = rng.integers(0, env.n_actions, STEPS)
        rewards = jnp.asarray(rng.standard_normal(STEPS), jnp.float32)
        episodes.append((rollout(env, p, actions), jnp.asarray(actions), rewards))
    spec_target = targets.n_step(3, 0.99, 3)
    out = {}
    for store in (True, False):
        spec = TrainSpec(env=env, agent=agent, n_episodes=2, store_commands=store)
        update = make_update(spec, precompute=precompute, pack_obs=pack_obs)
        net = spec.learner.network
        params0 = net.init(jax.random.PRNGKey(0), jnp.zeros((env.observation_size,)))
        learner = dqn.LearnerState(params=params0, target_params=params0, opt_state=update.optimizer.init(params0))
        buf = replay.init(spec.capacity_episodes, STEPS, spec.stored_obs_size)
        for obs, actions, rewards in episodes:
            partial, boot, weight = targets.episode_targets(rewards, spec_target, jnp.bool_(False), jnp.int32(STEPS))
            stored = obs if spec.command_window is None else spec.command_window.strip(obs)
            buf = replay.add_episode(buf, stored, actions, partial, boot, weight)
        index = replay.draw_transitions(buf, jax.random.PRNGKey(1), (agent.batch_size,))
        values = env.command_values(p) if store else None
        out[store] = jax.device_get(update.apply(learner, buf, index, values))
    for a, b in zip(jax.tree.leaves(out[True]), jax.tree.leaves(out[False])):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-7)
