"""Segment slots: episodes that end and restart inside fixed-length slots of env steps."""

from __future__ import annotations

import numpy as np
import pytest

gymnax = pytest.importorskip("gymnax", reason="gymnax is not installed (pip install -e '.[gymnax]')")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import jaxrl_delay as jd  # noqa: E402
from jaxrl_delay.learn import contract, dqn, targets, trainer  # noqa: E402
from jaxrl_delay.learn.trainer import RunParams, TrainSpec, make_batched  # noqa: E402


def reference_segment_targets(rewards, w, k, w_boot, terminated, ended):
    """The rule of targets.segment_targets written as a loop: walk the window until it is full,
    its episode ends or the segment ends."""
    T, total = len(rewards), float(np.sum(w))
    partial, index, weight = np.zeros(T), np.zeros(T, int), np.zeros(T)
    for t in range(T):
        s = t
        for j in range(k):
            s = t + j
            partial[t] += w[j] * rewards[s]
            if ended[s] or s == T - 1:
                break
        m = s - t + 1
        index[t] = T + s
        if terminated[s] and ended[s] and m <= k:
            weight[t] = 0.0
        elif m >= k or total == 0:
            weight[t] = w_boot
        else:
            weight[t] = w_boot + (1 - w_boot) * float(np.sum(w[m:])) / total
    return partial, index, weight


@pytest.mark.parametrize("name", ["one_step", "n_step", "delay_shifted", "filtered"])
def test_segment_targets_follow_the_rule(name):
    rng = np.random.default_rng(3)
    T, l_max = 41, 9
    rewards = rng.normal(1.0, 0.5, T).astype(np.float32)
    ended = rng.random(T) < 0.15
    terminated = ended & (rng.random(T) < 0.5)
    ended[[5, 6]] = True  # two episodes that end one step apart
    terminated[5] = True
    spec = {"one_step": lambda: targets.one_step(0.9, l_max),
            "n_step": lambda: targets.n_step(4, 0.9, l_max),
            "delay_shifted": lambda: targets.delay_shifted(3, 2, 0.9, l_max),
            "filtered": lambda: targets.filtered([0.2, 1.0, 0.7, 0.4, 0.3, 0.2], l_max, after_cut_value=0.1)}[name]()
    partial, index, weight = jax.jit(targets.segment_targets)(rewards, spec, terminated, ended)
    ref = reference_segment_targets(rewards.astype(np.float64), np.asarray(spec.reward_weights, np.float64),
                                    int(spec.bootstrap_offset), float(spec.bootstrap_weight), terminated, ended)
    np.testing.assert_allclose(np.asarray(partial), ref[0], rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(index), ref[1])
    np.testing.assert_allclose(np.asarray(weight), ref[2], rtol=1e-6)
    assert np.any(ref[2] == 0.0) and np.any((ref[2] > 0) & (ref[2] != float(spec.bootstrap_weight))) or name == "one_step"


def cartpole_task(delay_max=3):
    inner, inner_params = gymnax.make("CartPole-v1")
    wrapped = jd.DelayedAction(inner, d_max=delay_max, noop_action=jnp.int32(0))
    return jd.GymnaxTask(wrapped, wrapped.params(0, inner_params)), wrapped, inner_params


def small_spec(task, slots, segment=64, **agent):
    config = dict(hidden=(16, 16), train_every=4, batch_size=16, buffer_transitions=256,
                  learning_starts_episodes=1, **agent)
    return TrainSpec(env=task, agent=dqn.DQNConfig(**config), n_episodes=slots, segment_steps=segment)


def two_runs(wrapped, inner_params, delays=(2, 3)):
    return RunParams(env=jax.tree.map(lambda *x: jnp.stack(x), *[wrapped.params(d, inner_params) for d in delays]),
                     target=targets.stack([targets.one_step(0.99, 1)] * len(delays)),
                     seed=jnp.arange(len(delays), dtype=jnp.uint32))


@pytest.mark.slow
def test_segments_store_what_the_env_does_step_by_step():
    """The replay, the targets and the metrics of three segments against the env stepped by hand
    with the stored actions and the trainer's keys."""
    task, wrapped, inner_params = cartpole_task()
    spec = small_spec(task, 3)
    runs = two_runs(wrapped, inner_params)
    init, chunk = make_batched(spec)
    states, metrics = chunk(init(runs), runs, 0, 3)
    buf = jax.device_get(states.replay)
    params = wrapped.params(2, inner_params)
    step, reset = jax.jit(task.step), jax.jit(task.reset)
    obs, state = reset(trainer.run_key(0, 0, contract.ENV_RESET), params)
    T, length, episode_return, returns = 64, 0, 0.0, []
    for i in range(3):
        keys = jax.random.split(trainer.run_key(0, i, contract.ENV_STEP), T)
        for t in range(T):
            np.testing.assert_allclose(buf.obs[0, i, t], np.asarray(obs), rtol=1e-5, atol=1e-6)
            next_obs, state, reward, terminated, truncated, _ = step(keys[t], state, buf.actions[0, i, t], params)
            np.testing.assert_allclose(buf.obs[0, i, T + t], np.asarray(next_obs), rtol=1e-5, atol=1e-6)
            length, episode_return = length + 1, episode_return + float(reward)
            ended = bool(terminated | truncated) or length >= task.episode_steps
            assert buf.partial_return[0, i, t] == pytest.approx(float(reward))
            assert buf.bootstrap_index[0, i, t] == T + t
            assert buf.bootstrap_weight[0, i, t] == pytest.approx(0.0 if bool(terminated) else 0.99)
            obs = next_obs
            if ended:
                returns.append(episode_return)
                obs, state = reset(jax.random.fold_in(keys[t], contract.ENV_RESET), params)
                length, episode_return = 0, 0.0
    counts = np.asarray(metrics["episodes"])[0]
    assert counts.sum() == len(returns) > 3  # random CartPole episodes end early, inside the segments
    np.testing.assert_array_equal(np.asarray(buf.length[0]), [T, T, T, 0])  # 3 of the 4 slots hold a segment


@pytest.mark.slow
def test_segment_chunks_do_not_change_the_numbers():
    task, wrapped, inner_params = cartpole_task()
    spec = small_spec(task, 6)
    runs = two_runs(wrapped, inner_params)
    init, chunk = make_batched(spec)
    whole, m_whole = chunk(init(runs), runs, 0, 6)
    part, m_a = chunk(init(runs), runs, 0, 2)
    part, m_b = chunk(part, runs, 2, 4)
    for a, b in zip(jax.tree.leaves(whole), jax.tree.leaves(part)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(np.asarray(m_whole["return"]),
                                  np.concatenate([np.asarray(m_a["return"]), np.asarray(m_b["return"])], axis=1))


def test_segment_settings_are_checked():
    task, _, _ = cartpole_task()
    with pytest.raises(ValueError, match="segment_steps"):
        small_spec(task, 2, segment=0)
    with pytest.raises(ValueError, match="agent.train_every"):
        small_spec(task, 2, segment=63)
    with pytest.raises(ValueError, match="episode_params"):
        TrainSpec(env=task, agent=dqn.DQNConfig(), n_episodes=2, segment_steps=100,
                  episode_params=lambda key, params: params)
