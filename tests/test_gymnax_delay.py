"""Delay wrappers for gymnax envs against a hand-written reference: the inner env stepped with the
action (or observation) sequence shifted by d, for delays 0, 1, 3 and 7 vmapped in one jit."""

from __future__ import annotations

import numpy as np
import pytest

gymnax = pytest.importorskip("gymnax", reason="gymnax is not installed (pip install -e '.[gymnax]')")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from jaxrl_delay.envs.gymnax_delay import DelayedAction, DelayedObservation  # noqa: E402

DELAYS = [0, 1, 3, 7]
# CartPole runs every check fast; Acrobot (a costlier program to compile) runs them with the slow tests.
ACROBOT = pytest.param("Acrobot-v1", marks=pytest.mark.slow)
D_MAX, STEPS = 7, 60


def wrapped_rollouts(wrapper, params, actions, keys):
    """Every delay's rollout in ONE jitted program: vmap over the params' delay."""

    def one(p):
        obs, state = wrapper.reset(keys[0], p)

        def body(carry, x):
            state = carry
            a, k = x
            obs, state, reward, terminated, truncated, info = wrapper.step(k, state, a, p)
            return state, (obs, reward, terminated | truncated, info)

        return obs, jax.lax.scan(body, state, (actions, keys[1:]))[1]

    batched = jax.tree.map(lambda *xs: jnp.stack(xs), *[params.replace(delay=jnp.int32(d)) for d in DELAYS])
    return jax.jit(jax.vmap(one))(batched)


def make(env_id):
    """CartPole's random episodes end by termination; Acrobot's are cut at 25 steps (truncation)."""
    env, params = gymnax.make(env_id)
    return env, params.replace(max_steps_in_episode=25) if env_id == "Acrobot-v1" else params


def reference(env, params, actions, keys, delay, noop, shift="action"):
    """The inner env, stepped in Python with the delayed sequence (restarted at every reset)."""
    step, reset = jax.jit(env.step), jax.jit(env.reset)
    obs, state = reset(keys[0], params)
    history, chosen, out = [obs], [], []
    for t in range(STEPS):
        chosen.append(int(actions[t]))
        fill = noop[(len(chosen) - 1) % len(noop)] if isinstance(noop, list) else noop  # a cycle of noops in turn
        a = chosen[-1 - delay] if shift == "action" and len(chosen) > delay else (fill if shift == "action" else chosen[-1])
        obs, state, reward, terminated, truncated, _ = step(keys[t + 1], state, jnp.int32(a), params)
        done = bool(terminated | truncated)
        history.append(obs)
        # At an episode's end gymnax returns the next episode's first observation (auto-reset).
        seen = obs if shift == "action" or done else history[max(0, len(history) - 1 - delay)]
        out.append((np.asarray(seen), float(reward), done))
        if done:  # gymnax has reset: an empty delay line, a new first observation
            history, chosen = [obs], []
    return out


@pytest.mark.parametrize("env_id", ["CartPole-v1", ACROBOT])
def test_delayed_action_is_the_inner_env_with_shifted_actions(env_id):
    env, env_params = make(env_id)
    wrapper = DelayedAction(env, D_MAX, noop_action=jnp.int32(0))
    actions = jax.random.randint(jax.random.PRNGKey(1), (STEPS,), 0, env.num_actions)
    keys = jax.random.split(jax.random.PRNGKey(2), STEPS + 1)
    obs0, (obs, reward, done, info) = wrapped_rollouts(wrapper, wrapper.params(0, env_params), actions, keys)
    for i, d in enumerate(DELAYS):
        ref = reference(env, env_params, np.asarray(actions), keys, d, noop=0)
        np.testing.assert_array_equal(np.asarray(obs[i]), np.stack([r[0] for r in ref]))
        np.testing.assert_array_equal(np.asarray(reward[i]), [r[1] for r in ref])
        np.testing.assert_array_equal(np.asarray(done[i]), [r[2] for r in ref])
    assert np.asarray(done).any(), "no episode ended: the auto-reset of the line went untested"
    assert not np.array_equal(np.asarray(obs[0]), np.asarray(obs[-1]))  # the delay changed something


@pytest.mark.parametrize("env_id, cycle", [("CartPole-v1", [0, 1]), pytest.param("Acrobot-v1", [2, 0, 1], marks=pytest.mark.slow)])
def test_a_cycle_of_noops_acts_in_turn_while_the_line_fills(env_id, cycle):
    env, env_params = make(env_id)
    wrapper = DelayedAction(env, D_MAX, noop_action=jnp.asarray(cycle, jnp.int32), noop_cycle=True)
    actions = jax.random.randint(jax.random.PRNGKey(5), (STEPS,), 0, env.num_actions)
    keys = jax.random.split(jax.random.PRNGKey(6), STEPS + 1)
    _, (obs, reward, done, info) = wrapped_rollouts(wrapper, wrapper.params(0, env_params), actions, keys)
    for i, d in enumerate(DELAYS):
        ref = reference(env, env_params, np.asarray(actions), keys, d, noop=cycle)
        np.testing.assert_array_equal(np.asarray(obs[i]), np.stack([r[0] for r in ref]))
        np.testing.assert_array_equal(np.asarray(reward[i]), [r[1] for r in ref])
    np.testing.assert_array_equal(np.asarray(info["applied_action"][-1][:D_MAX]), [cycle[t % len(cycle)]
                                                                                   for t in range(D_MAX)])
    augmented = DelayedAction(env, D_MAX, noop_action=jnp.asarray(cycle, jnp.int32), noop_cycle=True, augment=True)
    obs, state = augmented.reset(keys[0], augmented.params(3, env_params))
    n = env.num_actions
    pending = np.asarray(obs[-D_MAX * n:]).reshape(D_MAX, n)
    np.testing.assert_array_equal(pending[:3].argmax(1), [cycle[t % len(cycle)] for t in range(3)])
    assert np.all(pending[3:] == 0)
    with pytest.raises(ValueError, match="noop_cycle"):
        DelayedAction(env, D_MAX, noop_action=jnp.int32(0), noop_cycle=True)


@pytest.mark.parametrize("env_id", ["CartPole-v1", ACROBOT])
def test_delayed_observation_is_the_inner_env_seen_late(env_id):
    env, env_params = make(env_id)
    wrapper = DelayedObservation(env, D_MAX)
    actions = jax.random.randint(jax.random.PRNGKey(3), (STEPS,), 0, env.num_actions)
    keys = jax.random.split(jax.random.PRNGKey(4), STEPS + 1)
    _, (obs, reward, done, _) = wrapped_rollouts(wrapper, wrapper.params(0, env_params), actions, keys)
    for i, d in enumerate(DELAYS):
        ref = reference(env, env_params, np.asarray(actions), keys, d, noop=None, shift="observation")
        np.testing.assert_array_equal(np.asarray(obs[i]), np.stack([r[0] for r in ref]))
        np.testing.assert_array_equal(np.asarray(reward[i]), [r[1] for r in ref])


def test_augmented_state_holds_the_actions_in_flight_one_hot():
    env, env_params = gymnax.make("CartPole-v1")
    wrapper = DelayedAction(env, D_MAX, noop_action=jnp.int32(0), augment=True)
    params = wrapper.params(3, env_params)
    space = wrapper.observation_space(params)
    obs, state = wrapper.reset(jax.random.PRNGKey(0), params)
    assert obs.shape == space.shape == (4 + D_MAX * 2,)
    assert np.all(np.asarray(obs[4:]).reshape(D_MAX, 2)[:3] == [1, 0])  # the noop is in flight at the start
    for a, k in zip([1, 1, 0], jax.random.split(jax.random.PRNGKey(1), 3)):
        obs, state, *_ = wrapper.step(k, state, jnp.int32(a), params)
    pending = np.asarray(obs[4:]).reshape(D_MAX, 2)
    np.testing.assert_array_equal(pending[:3], [[0, 1], [0, 1], [1, 0]])  # soonest first: 1, 1, then 0
    assert np.all(pending[3:] == 0)  # nothing in flight past the delay


def test_action_pytrees_and_bad_delays():
    env, env_params = gymnax.make("CartPole-v1")
    wrapper = DelayedAction(env, 2, noop_action=jnp.int32(0))
    with pytest.raises(ValueError, match="delay"):
        wrapper.params(3, env_params)
    with pytest.raises(ValueError, match="d_max"):
        DelayedAction(env, -1, noop_action=0)
    assert wrapper.action_space(wrapper.params(1)).n == 2
    # A pytree action: the line holds every leaf, and they come out delayed together.
    from jaxrl_delay.envs import delay as delay_line

    line = delay_line.full(2, {"a": jnp.int32(0), "b": jnp.zeros(2)})
    line = delay_line.push(line, {"a": jnp.int32(5), "b": jnp.ones(2)})
    got = delay_line.read(line, 1)
    assert int(got["a"]) == 0 and np.all(np.asarray(got["b"]) == 0)
    got = delay_line.read(line, 0)
    assert int(got["a"]) == 5 and np.all(np.asarray(got["b"]) == 1)


def test_pending_pytrees_keep_their_dtypes_and_pad_with_the_fill():
    """The one ring buffer's pending read, as the augmented state uses it: soonest first, padded
    with the fill (here a noop pytree) beyond the delay, integer leaves still integers."""
    from jaxrl_delay.envs import delay as delay_line

    line = delay_line.full(4, {"a": jnp.int32(-1), "b": jnp.zeros(2)})
    for t in (1, 2, 3):
        line = delay_line.push(line, {"a": jnp.int32(t), "b": jnp.full(2, 10.0 * t)})
    assert delay_line.size(line) == 5
    got = delay_line.pending(line, 2, fill={"a": jnp.int32(7), "b": jnp.full(2, -3.0)})
    assert got["a"].dtype == jnp.int32 and got["b"].shape == (4, 2)
    np.testing.assert_array_equal(np.asarray(got["a"]), [2, 3, 7, 7])
    np.testing.assert_array_equal(np.asarray(got["b"]), [[20, 20], [30, 30], [-3, -3], [-3, -3]])
    # One scalar fill pads every leaf; a delay past what was pushed reads the line's initial value.
    got = delay_line.pending(line, 4)
    np.testing.assert_array_equal(np.asarray(got["a"]), [-1, 1, 2, 3])
    np.testing.assert_array_equal(np.asarray(delay_line.in_flight(line, 2)), [True, True, False, False])
    # The delay is traced: one program reads every delay.
    by_delay = jax.jit(jax.vmap(lambda d: delay_line.pending(line, d, fill=0)["a"]))(jnp.arange(5))
    np.testing.assert_array_equal(np.asarray(by_delay), [[0, 0, 0, 0], [3, 0, 0, 0], [2, 3, 0, 0],
                                                         [1, 2, 3, 0], [-1, 1, 2, 3]])


def test_pending_actions_beyond_the_delay_are_the_noop():
    env, env_params = gymnax.make("CartPole-v1")
    wrapper = DelayedAction(env, 4, noop_action=jnp.int32(1))
    params = wrapper.params(2, env_params)
    _, state = wrapper.reset(jax.random.PRNGKey(0), params)
    for a, k in zip([0, 0, 0], jax.random.split(jax.random.PRNGKey(1), 3)):
        _, state, *_ = wrapper.step(k, state, jnp.int32(a), params)
    values, in_flight = wrapper.pending(state, params)
    np.testing.assert_array_equal(np.asarray(values), [0, 0, 1, 1])
    np.testing.assert_array_equal(np.asarray(in_flight), [True, True, False, False])
