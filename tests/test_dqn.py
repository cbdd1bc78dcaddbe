"""Unit tests of the learner's pieces: dqn (loss, epsilon, acting, config), TrainSpec, replay.

Fast (a few seconds on a 2-core CPU): no training loop runs here; see test_learning.py.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _probes import ConstantRewardEnv
from _reference import Batch, td_loss, update
from _reference import sample as replay_sample

from jaxrl_delay.learn import dqn, replay
from jaxrl_delay.learn.trainer import TrainSpec

# --------------------------------------------------------------------------
# td_loss against a hand computation
# --------------------------------------------------------------------------

NET = dqn.QNetwork(hidden=(3,), n_actions=2, activation="relu")


def _params(rng):
    """Hand-made float32 params for NET (2 inputs -> 3 relu -> 2 actions)."""
    def dense(n_in, n_out):
        return {
            "kernel": jnp.asarray(rng.normal(size=(n_in, n_out)), jnp.float32),
            "bias": jnp.asarray(rng.normal(size=(n_out,)) * 0.5, jnp.float32),
        }

    return {"params": {"Dense_0": dense(2, 3), "Dense_1": dense(3, 2)}}


def _forward(params, obs):
    """The MLP in float64 NumPy."""
    p = jax.tree.map(lambda x: np.asarray(x, np.float64), params)["params"]
    h = np.maximum(np.asarray(obs, np.float64) @ p["Dense_0"]["kernel"] + p["Dense_0"]["bias"], 0.0)
    return h @ p["Dense_1"]["kernel"] + p["Dense_1"]["bias"]


def _huber(e, delta):
    a = np.abs(e)
    return np.where(a <= delta, 0.5 * e**2, delta * (a - 0.5 * delta))


@pytest.fixture(scope="module")
def tiny():
    """Online and target params and a batch of 6 on which the two argmaxes disagree somewhere."""
    rng = np.random.default_rng(7)
    for _ in range(100):
        online, target = _params(rng), _params(rng)
        obs = rng.normal(size=(6, 2))
        boot = rng.normal(size=(6, 2))
        if np.any(_forward(online, boot).argmax(1) != _forward(target, boot).argmax(1)):
            break
    batch = Batch(
        obs=jnp.asarray(obs, jnp.float32),
        actions=jnp.asarray([0, 1, 1, 0, 1, 0], jnp.int32),
        # Spread partial returns so errors land on both sides of the huber delta.
        partial_return=jnp.asarray([0.1, -3.0, 2.5, 0.0, 7.0, -0.4], jnp.float32),
        bootstrap_weight=jnp.asarray([0.9, 0.9, 0.0, 0.5, 0.81, 1.0], jnp.float32),
        bootstrap_obs=jnp.asarray(boot, jnp.float32),
    )
    return online, target, batch


def _hand_loss(online, target, batch, loss, delta, double):
    q = _forward(online, batch.obs)
    a = np.asarray(batch.actions)
    q_taken = q[np.arange(len(a)), a]
    q_next_target = _forward(target, batch.bootstrap_obs)
    if double:
        best = _forward(online, batch.bootstrap_obs).argmax(1)
        next_value = q_next_target[np.arange(len(a)), best]
    else:
        next_value = q_next_target.max(1)
    y = np.asarray(batch.partial_return, np.float64) + np.asarray(batch.bootstrap_weight, np.float64) * next_value
    e = q_taken - y
    per = _huber(e, delta) if loss == "huber" else 0.5 * e**2
    return per.mean(), q_taken.mean(), e


@pytest.mark.parametrize("loss,delta", [("huber", 1.0), ("huber", 2.5), ("squared", 1.0)])
@pytest.mark.parametrize("double", [False, True])
def test_td_loss_matches_hand_computation(tiny, loss, delta, double):
    online, target, batch = tiny
    cfg = dqn.DQNConfig(hidden=(3,), loss=loss, huber_delta=delta, double=double)
    got, q_mean = td_loss(online, target, batch, NET, cfg)
    want, want_q, errors = _hand_loss(online, target, batch, loss, delta, double)
    if loss == "huber":  # the batch must exercise both huber branches
        assert np.any(np.abs(errors) <= delta) and np.any(np.abs(errors) > delta)
    np.testing.assert_allclose(float(got), want, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(float(q_mean), want_q, rtol=1e-5, atol=1e-6)


def test_double_dqn_evaluates_the_online_argmax_with_the_target_net(tiny):
    """Double and plain DQN differ on this batch, and only through the argmax choice."""
    online, target, batch = tiny
    plain = td_loss(online, target, batch, NET, dqn.DQNConfig(hidden=(3,), loss="squared"))[0]
    double = td_loss(online, target, batch, NET, dqn.DQNConfig(hidden=(3,), loss="squared", double=True))[0]
    assert abs(float(plain) - float(double)) > 1e-4
    # With online == target params the two rules coincide.
    same_p = td_loss(online, online, batch, NET, dqn.DQNConfig(hidden=(3,), loss="squared"))[0]
    same_d = td_loss(online, online, batch, NET, dqn.DQNConfig(hidden=(3,), loss="squared", double=True))[0]
    assert float(same_p) == float(same_d)


def test_loss_gradient_treats_the_target_as_a_constant(tiny):
    """grad td_loss == grad of 0.5 (Q(s,a) - y)^2 with y computed beforehand (even with target == online)."""
    online, _, batch = tiny
    cfg = dqn.DQNConfig(hidden=(3,), loss="squared", double=True)
    grad = jax.grad(lambda p: td_loss(p, online, batch, NET, cfg)[0])(online)
    # With target_params also being differentiated (the same pytree), the target must not
    # contribute: compare with an explicitly constant target.
    grad_tied = jax.grad(lambda p: td_loss(p, p, batch, NET, cfg)[0])(online)
    q_next = NET.apply(online, batch.bootstrap_obs)
    best = jnp.argmax(q_next, axis=-1)
    y = batch.partial_return + batch.bootstrap_weight * jnp.take_along_axis(q_next, best[:, None], -1)[:, 0]

    def fixed(p):
        q = jnp.take_along_axis(NET.apply(p, batch.obs), batch.actions[:, None], -1)[:, 0]
        return jnp.mean(0.5 * (q - y) ** 2)

    want = jax.grad(fixed)(online)
    for g in (grad, grad_tied):
        for a, b in zip(jax.tree.leaves(g), jax.tree.leaves(want)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)


def test_update_takes_one_optimiser_step_downhill(tiny):
    online, target, batch = tiny
    cfg = dqn.DQNConfig(hidden=(3,), loss="squared", optimizer="sgd", learning_rate=1e-2, max_grad_norm=1e6)
    opt = dqn.make_optimizer(cfg)
    state = dqn.LearnerState(params=online, target_params=target, opt_state=opt.init(online))
    new, loss, q_mean = update(state, batch, NET, opt, cfg)
    before, want_q, _ = _hand_loss(online, target, batch, "squared", 1.0, False)
    np.testing.assert_allclose(float(loss), before, rtol=1e-5)  # the loss reported is the pre-step loss
    np.testing.assert_allclose(float(q_mean), want_q, rtol=1e-5, atol=1e-6)
    after = float(td_loss(new.params, target, batch, NET, cfg)[0])
    assert after < before
    # Plain SGD: params move by exactly -lr * grad; the target net is untouched.
    grad = jax.grad(lambda p: td_loss(p, target, batch, NET, cfg)[0])(online)
    for p0, p1, g in zip(jax.tree.leaves(online), jax.tree.leaves(new.params), jax.tree.leaves(grad)):
        np.testing.assert_allclose(np.asarray(p1), np.asarray(p0 - 1e-2 * g), rtol=1e-5, atol=1e-7)
    for a, b in zip(jax.tree.leaves(new.target_params), jax.tree.leaves(target)):
        assert np.array_equal(np.asarray(a), np.asarray(b))


def test_gradient_clipping_bounds_the_step(tiny):
    online, target, batch = tiny
    cfg = dqn.DQNConfig(hidden=(3,), loss="squared", optimizer="sgd", learning_rate=1.0, max_grad_norm=1e-3)
    opt = dqn.make_optimizer(cfg)
    state = dqn.LearnerState(params=online, target_params=target, opt_state=opt.init(online))
    new, _, _ = update(state, batch, NET, opt, cfg)
    pairs = zip(jax.tree.leaves(new.params), jax.tree.leaves(online))
    step = np.sqrt(sum(float(jnp.sum((a - b) ** 2)) for a, b in pairs))
    np.testing.assert_allclose(step, 1e-3, rtol=1e-4)


# --------------------------------------------------------------------------
# Epsilon schedule and epsilon-greedy
# --------------------------------------------------------------------------


def test_epsilon_schedule_endpoints_and_linearity():
    cfg = dqn.DQNConfig(epsilon_start=0.9, epsilon_end=0.1, epsilon_decay_fraction=0.5)
    n = 40  # decays over the first 20 episodes
    eps = np.array([float(dqn.epsilon(cfg, e, n)) for e in range(n)])
    assert eps[0] == pytest.approx(0.9)
    np.testing.assert_allclose(eps[20:], 0.1, atol=1e-7)
    np.testing.assert_allclose(eps[:21], 0.9 - 0.8 * np.arange(21) / 20, atol=1e-6)  # linear
    assert np.all(np.diff(eps) <= 1e-7)
    # Traced episode index (as in the trainer) gives the same values.
    traced = jax.jit(lambda e: dqn.epsilon(cfg, e, n))(jnp.arange(n))
    np.testing.assert_allclose(np.asarray(traced), eps, atol=1e-6)


def test_epsilon_schedule_short_runs_and_full_fraction():
    full = dqn.DQNConfig(epsilon_start=1.0, epsilon_end=0.0, epsilon_decay_fraction=1.0)
    assert float(dqn.epsilon(full, 5, 10)) == pytest.approx(0.5)
    assert float(dqn.epsilon(full, 10, 10)) == pytest.approx(0.0)
    # One episode: the decay length is at least one episode, so it starts at epsilon_start.
    one = dqn.DQNConfig(epsilon_start=0.7, epsilon_end=0.2, epsilon_decay_fraction=0.1)
    assert float(dqn.epsilon(one, 0, 1)) == pytest.approx(0.7)
    assert float(dqn.epsilon(one, 1, 1)) == pytest.approx(0.2)
    # An increasing schedule is allowed (start < end) and still linear.
    up = dqn.DQNConfig(epsilon_start=0.0, epsilon_end=1.0, epsilon_decay_fraction=0.5)
    assert float(dqn.epsilon(up, 2, 8)) == pytest.approx(0.5)


def test_epsilon_greedy_takes_the_random_action_iff_uniform_below_eps():
    q = jnp.asarray([[0.0, 2.0, 1.0], [5.0, -1.0, 0.0], [0.0, 0.0, 3.0], [1.0, 4.0, 2.0]])
    greedy = np.array([1, 0, 2, 1])
    random_action = jnp.asarray([0, 2, 1, 1])
    eps = 0.3
    uniform = jnp.asarray([0.29, 0.3, 0.31, 0.0])
    got = np.asarray(dqn.epsilon_greedy(q, eps, uniform, random_action))
    np.testing.assert_array_equal(got, [0, 0, 2, 1])  # row 1: u == eps -> greedy
    # eps = 0: always greedy; eps = 1: always the random action (u in [0, 1)).
    u = jnp.asarray([0.0, 0.5, 0.999, 0.2])
    np.testing.assert_array_equal(np.asarray(dqn.epsilon_greedy(q, 0.0, u, random_action)), greedy)
    np.testing.assert_array_equal(np.asarray(dqn.epsilon_greedy(q, 1.0, u, random_action)), random_action)
    # Single observation (the trainer's per-step call).
    assert int(dqn.epsilon_greedy(q[0], 0.5, 0.6, 2)) == 1
    assert int(dqn.epsilon_greedy(q[0], 0.5, 0.4, 2)) == 2


# --------------------------------------------------------------------------
# Config validation
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "field,value",
    [
        ("hidden", ()),
        ("hidden", (40, 0)),
        ("hidden", (40.5,)),
        ("activation", "sigmoid"),
        ("learning_rate", 0.0),
        ("learning_rate", float("nan")),
        ("optimizer", "lion"),
        ("loss", "l1"),
        ("gamma", 1.01),
        ("gamma", -0.1),
        ("batch_size", 0),
        ("train_every", 0),
        ("target_period_episodes", 0),
        ("buffer_transitions", 0),
        ("updates_per_step", -1),
        ("learning_starts_episodes", 0),
        ("epsilon_start", 1.5),
        ("epsilon_end", -0.1),
        ("epsilon_decay_fraction", 0.0),
        ("epsilon_decay_fraction", 1.5),
        ("max_grad_norm", 0.0),
        ("max_grad_norm", float("inf")),
    ],
)
def test_dqn_config_refuses_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"agent\.{field}\b"):
        dqn.DQNConfig(**{field: value})


def test_dqn_config_defaults_are_valid_and_hashable():
    cfg = dqn.DQNConfig()
    assert hash(cfg) == hash(dqn.DQNConfig())
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.gamma = 0.5  # type: ignore[misc]


def test_train_spec_refuses_train_every_not_dividing_the_episode():
    env = ConstantRewardEnv(episode_steps=30)
    with pytest.raises(ValueError, match=r"agent\.train_every"):
        TrainSpec(env=env, agent=dqn.DQNConfig(train_every=4), n_episodes=3)
    with pytest.raises(ValueError, match=r"n_episodes"):
        TrainSpec(env=env, agent=dqn.DQNConfig(train_every=5), n_episodes=0)
    spec = TrainSpec(env=env, agent=dqn.DQNConfig(train_every=5, buffer_transitions=100), n_episodes=3)
    assert spec.capacity_episodes == 3  # whole episodes: 100 // 30


@dataclasses.dataclass(frozen=True)
class _IdleEnv(ConstantRewardEnv):
    """Three actions, of which action 1 applies no control (the env's ``idle_action`` hook)."""

    n_actions: int = 3
    idle_action: int = 1


def test_the_dqn_learner_abstains_to_the_envs_idle_action():
    """It is built once with the spec, takes the idle action from the env, and abstains as
    :func:`dqn.abstaining_greedy` does; on an env without an idle action it refuses to abstain."""
    spec = TrainSpec(env=_IdleEnv(), agent=dqn.DQNConfig(hidden=(8,)), n_episodes=2)
    learner = spec.learner
    assert learner is spec.learner and learner.idle_action == 1
    params = learner.init_params(jax.random.PRNGKey(0), 1)
    obs = jnp.ones((1,), jnp.float32)
    q = learner.network.apply(params, obs)
    for margin in (0.0, 0.5, jnp.inf):
        assert int(learner.abstain(params, obs, margin)) == int(dqn.abstaining_greedy(q, margin, 1))
    assert int(learner.abstain(params, obs, jnp.inf)) == 1
    plain = TrainSpec(env=ConstantRewardEnv(), agent=dqn.DQNConfig(hidden=(8,)), n_episodes=2).learner
    with pytest.raises(ValueError, match="abstain.margins: DQN abstains by taking the env's idle action"):
        plain.abstain(params, obs, 0.0)


# --------------------------------------------------------------------------
# Replay
# --------------------------------------------------------------------------

T_STEPS = 5


def _episode(marker):
    """An episode whose every entry encodes (marker, t)."""
    t = np.arange(T_STEPS + 1)
    obs = np.stack([np.full(T_STEPS + 1, marker, np.float32), t.astype(np.float32)], axis=1)
    actions = (marker * 10 + np.arange(T_STEPS)) % 7
    partial = marker * 100.0 + np.arange(T_STEPS)
    boot_index = np.minimum(np.arange(T_STEPS) + 1 + marker % 3, T_STEPS)  # a marker-dependent offset
    boot_weight = 0.5 + 0.01 * marker + 0.001 * np.arange(T_STEPS)
    return obs, actions, partial, boot_index, boot_weight


def test_capacity_in_episodes():
    assert replay.capacity_in_episodes(60000, 6000) == 10
    assert replay.capacity_in_episodes(59999, 6000) == 9
    assert replay.capacity_in_episodes(10, 6000) == 1


def test_replay_ring_overwrites_the_oldest_episode():
    buf = replay.init(3, T_STEPS, 2)
    add = jax.jit(replay.add_episode)
    for marker in range(5):
        buf = add(buf, *(jnp.asarray(x) for x in _episode(marker)))
    assert int(buf.count) == 5
    # Slots hold episodes 3, 4, 2 (episode i goes to slot i % 3).
    for slot, marker in enumerate([3, 4, 2]):
        obs, actions, partial, boot_index, boot_weight = _episode(marker)
        np.testing.assert_array_equal(np.asarray(buf.obs[slot]), obs)
        np.testing.assert_array_equal(np.asarray(buf.actions[slot]), actions)
        np.testing.assert_allclose(np.asarray(buf.partial_return[slot]), partial)
        np.testing.assert_array_equal(np.asarray(buf.bootstrap_index[slot]), boot_index)
        np.testing.assert_allclose(np.asarray(buf.bootstrap_weight[slot]), boot_weight, rtol=1e-6)
    assert buf.actions.dtype == jnp.int32 and buf.bootstrap_index.dtype == jnp.int32


def _check_batch(batch, allowed_markers):
    obs = np.asarray(batch.obs)
    markers, ts = obs[:, 0].astype(int), obs[:, 1].astype(int)
    assert set(markers) <= set(allowed_markers)
    assert np.all((ts >= 0) & (ts < T_STEPS))  # s_T is never a sampled state
    for i, (m, t) in enumerate(zip(markers, ts)):
        _, actions, partial, boot_index, boot_weight = _episode(m)
        assert int(batch.actions[i]) == actions[t]
        assert float(batch.partial_return[i]) == pytest.approx(partial[t])
        assert float(batch.bootstrap_weight[i]) == pytest.approx(boot_weight[t], rel=1e-6)
        # bootstrap_obs is the same episode's obs at the stored bootstrap index.
        np.testing.assert_array_equal(np.asarray(batch.bootstrap_obs[i]), [m, boot_index[t]])
    return markers, ts


def test_replay_samples_only_filled_episodes_and_the_stored_bootstrap_obs():
    buf = replay.init(4, T_STEPS, 2)
    for marker in (1, 2):  # markers != 0, so an empty (all-zero) slot would be visible
        buf = replay.add_episode(buf, *(jnp.asarray(x) for x in _episode(marker)))
    sample = jax.jit(replay_sample, static_argnums=2)
    batch = sample(buf, jax.random.PRNGKey(0), 400)
    markers, ts = _check_batch(batch, {1, 2})
    # Uniform over the 2 x T stored transitions: every one appears in 400 draws.
    assert len(set(zip(markers, ts))) == 2 * T_STEPS
    # After wrapping, all slots are live and the overwritten episode is gone.
    for marker in (3, 4, 5):
        buf = replay.add_episode(buf, *(jnp.asarray(x) for x in _episode(marker)))
    markers, _ = _check_batch(sample(buf, jax.random.PRNGKey(1), 400), {2, 3, 4, 5})
    assert set(markers) == {2, 3, 4, 5}


def test_replay_sample_depends_on_the_key_only():
    buf = replay.init(2, T_STEPS, 2)
    buf = replay.add_episode(buf, *(jnp.asarray(x) for x in _episode(1)))
    a = replay_sample(buf, jax.random.PRNGKey(3), 32)
    b = replay_sample(buf, jax.random.PRNGKey(3), 32)
    c = replay_sample(buf, jax.random.PRNGKey(4), 32)
    assert np.array_equal(np.asarray(a.obs), np.asarray(b.obs))
    assert not np.array_equal(np.asarray(a.obs), np.asarray(c.obs))
