"""Does the learner learn? Probe environments with known Q*, seeds, resume, delayed credit.

Every training run here goes through ``train.make_batched`` (jit + shard_map + vmap over
runs), so each test trains several seeds / methods in one compiled call. Budgets are small
(episodes of 32-400 steps, at most ~50 episodes); the whole file takes well under a minute
of training on a 2-core CPU, most of it compilation.

The probes (``_probes.py``) have known optimal values:

* ConstantRewardEnv: Q* = 1 / (1 - g) for every action (10 at g = 0.9), only if the time
  limit is bootstrapped through (treating it as termination gives a lower fixed point:
  about 7.8 for one-step targets and 32-step episodes);
* MatchCueEnv at g = 0: Q*(c, a) = +1 if a == c else -1;
* NextStepRewardEnv (reward paid one step after the action): Q*(c, p, a) = p + g (+-1) + g^2/(1-g);
* DelayedCueEnv: an action-effect delay of d steps; see test_delay_aware_target_...
"""

from __future__ import annotations

import dataclasses
import functools

import _probes as P
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrl_delay.learn import dqn, targets
from jaxrl_delay.learn.trainer import (
    RunParams,
    TrainSpec,
    make_batched,
    pad_runs,
    run_key,
)

N_DEVICES = len(jax.local_devices())


@functools.lru_cache(maxsize=None)
def batched(spec: TrainSpec):
    """One (init, chunk) pair per TrainSpec, so tests sharing a spec share its compilation."""
    return make_batched(spec)


def make_runs(env_params, specs, seeds) -> RunParams:
    assert len(specs) == len(seeds) and len(seeds) % N_DEVICES == 0
    return RunParams(env=env_params, target=targets.stack(specs), seed=jnp.asarray(seeds, jnp.uint32))


def train_runs(spec: TrainSpec, runs: RunParams, chunks=None):
    """Train from scratch in chunks of episodes; returns (final states, metrics (runs, episodes))."""
    init, chunk = batched(spec)
    states = init(runs)
    chunks = (spec.n_episodes,) if chunks is None else chunks
    first, metrics = 0, []
    for n in chunks:
        states, m = chunk(states, runs, first, n)
        metrics.append(m)
        first += n
    metrics = jax.tree.map(lambda *xs: jnp.concatenate(xs, axis=1), *metrics)
    return jax.device_get(states), jax.device_get(metrics)


def probe_agent(**kw) -> dqn.DQNConfig:
    base = dict(
        hidden=(16, 16),
        learning_rate=3e-3,
        batch_size=32,
        train_every=1,
        epsilon_start=1.0,
        epsilon_end=1.0,  # uniform exploration: every action's value is learned
        target_period_episodes=1,
        buffer_transitions=10_000,
    )
    base.update(kw)
    return dqn.DQNConfig(**base)


CUE_OBS = np.eye(2, dtype=np.float32)  # one_hot(cue 0), one_hot(cue 1)


# --------------------------------------------------------------------------
# Probes with known Q*
# --------------------------------------------------------------------------


@pytest.mark.slow
def test_constant_reward_probe_learns_q_star_one_step_and_n_step():
    """Q* = 1/(1-0.9) = 10 for both actions, to 5 %, with one-step and 5-step targets.

    Only holds if the last step of each (time-limited) episode bootstraps from s_T with the
    right weight (one-step: gamma; n-step cut at m < n steps left: gamma^m). Measured: one-step
    9.94-9.95, 5-step 10.00 (bootstrapping the time limit as a termination gives ~7.8).
    """
    g = 0.9
    env = P.ConstantRewardEnv(episode_steps=32)
    spec = TrainSpec(env=env, agent=probe_agent(gamma=g), n_episodes=48)
    seeds = [0, 1, 2, 3]
    methods = [targets.one_step(g, 8), targets.one_step(g, 8), targets.n_step(5, g, 8), targets.n_step(5, g, 8)]
    states, metrics = train_runs(spec, make_runs(P.params_for(seeds), methods, seeds))
    q = np.asarray(P.batched_q(spec.learner.network, states.learner.params, [[1.0]]))[:, 0]  # (runs, actions)
    q_star = 1.0 / (1.0 - g)
    print("constant-reward Q (one-step, one-step, 5-step, 5-step):", q.round(3).tolist())
    np.testing.assert_allclose(q, q_star, rtol=0.05)
    np.testing.assert_allclose(q[2:], q_star, rtol=0.01)  # n-step contracts at 0.9^5 per sync
    # The logged mean Q of the taken actions agrees with the network.
    np.testing.assert_allclose(metrics["q_mean"][:, -1], q.mean(axis=1), rtol=0.02)
    assert np.all(metrics["mean_reward"] == 1.0)


@pytest.mark.slow
def test_match_cue_probe_learns_plus_minus_one_at_gamma_zero():
    """Q*(c, a) = +1 if a == c else -1 (gamma 0), within 0.15 absolute. Measured: exact to 1e-3."""
    env = P.MatchCueEnv(episode_steps=32)
    spec = TrainSpec(env=env, agent=probe_agent(gamma=0.0), n_episodes=20)
    seeds = [0, 1]
    states, _ = train_runs(spec, make_runs(P.params_for(seeds), [targets.one_step(0.0, 2)] * 2, seeds))
    q = np.asarray(P.batched_q(spec.learner.network, states.learner.params, CUE_OBS))  # (runs, cue, action)
    print("match-cue Q:", q.round(3).tolist())
    want = np.where(np.eye(2, dtype=bool), 1.0, -1.0)
    assert np.abs(q - want[None]).max() <= 0.15


@pytest.mark.slow
def test_next_step_reward_probe_learns_the_delayed_consequence():
    """Reward paid one step after the action; Q* = p + 0.5 (+-1) + 0.5 within 0.15 absolute.

    The matching action is worth 2 gamma = 1 more, although it earns nothing at its own step.
    Measured: max error below 1e-3 (tolerance 0.1).
    """
    g = 0.5
    env = P.NextStepRewardEnv(episode_steps=32)
    spec = TrainSpec(env=env, agent=probe_agent(gamma=g, hidden=(32, 32)), n_episodes=30)
    seeds = [0, 1]
    states, _ = train_runs(spec, make_runs(P.params_for(seeds), [targets.one_step(g, 2)] * 2, seeds))
    # p = 0 occurs only at t = 0, and with one cue only (the cue sequence is fixed per run), so
    # it is not a state the learner is asked to get right.
    cases = [(c, p) for c in (0, 1) for p in (-1.0, 1.0)]
    obs = [[1.0 - c, float(c), p] for c, p in cases]
    q = np.asarray(P.batched_q(spec.learner.network, states.learner.params, obs))  # (runs, case, action)
    want = np.array([[env.q_star(c, p, a, g) for a in (0, 1)] for c, p in cases])
    err = np.abs(q - want[None])
    print("next-step-reward max |Q - Q*| per (cue, pending):", dict(zip(cases, err.max(axis=(0, 2)).round(4).tolist())))
    assert err.max() <= 0.1
    # The greedy action matches the cue in every case.
    assert np.all(q.argmax(-1) == np.array([c for c, _ in cases])[None])


# --------------------------------------------------------------------------
# Seeds, reproducibility, chunked training (the basis of checkpoint-resume)
# --------------------------------------------------------------------------

SEED_ENV = P.MatchCueEnv(episode_steps=16)
SEED_SPEC = TrainSpec(
    env=SEED_ENV,
    agent=probe_agent(gamma=0.5, batch_size=8, train_every=2, epsilon_start=1.0, epsilon_end=0.2,
                      epsilon_decay_fraction=0.5, buffer_transitions=48),  # 3 slots: the ring wraps
    n_episodes=4,
)
SEEDS = [3, 4, 5, 3]  # runs 0 and 3 share a seed and sit on different devices (with 2 devices)


def seed_runs():
    # Every run sees the same environment (cue seed 11): only the learner's seed differs.
    env_params = P.params_for([11] * len(SEEDS))
    return make_runs(env_params, [targets.one_step(0.5, 2)] * len(SEEDS), SEEDS)


def leaves(tree):
    return [np.asarray(x) for x in jax.tree.leaves(tree)]


def run_slice(tree, i):
    return jax.tree.map(lambda x: np.asarray(x)[i], tree)


def assert_trees_equal(a, b):
    la, lb = leaves(a), leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb):
        assert x.dtype == y.dtype and x.shape == y.shape
        assert np.array_equal(x, y, equal_nan=True)


def trees_differ(a, b):
    return any(not np.array_equal(x, y, equal_nan=True) for x, y in zip(leaves(a), leaves(b)))


@pytest.fixture(scope="module")
def seed_training():
    return train_runs(SEED_SPEC, seed_runs())


def test_run_key_streams_are_distinct():
    keys = {
        tuple(np.asarray(jax.random.key_data(run_key(jnp.uint32(s), e, stream))).tolist())
        for s in (0, 1) for e in (0, 1, 2) for stream in range(4)
    }
    assert len(keys) == 2 * 3 * 4


@pytest.mark.slow
def test_distinct_seeds_give_distinct_runs(seed_training):
    states, metrics = seed_training
    init, _ = batched(SEED_SPEC)
    init_params = jax.device_get(init(seed_runs()).learner.params)
    for i, j in [(0, 1), (0, 2), (1, 2)]:
        assert trees_differ(run_slice(init_params, i), run_slice(init_params, j)), "init params"
        assert trees_differ(run_slice(states.learner.params, i), run_slice(states.learner.params, j))
        # Exploration differs (the actions stored in the replay), and so do the losses.
        assert not np.array_equal(states.replay.actions[i], states.replay.actions[j])
        assert not np.array_equal(metrics["loss"][i, 1:], metrics["loss"][j, 1:])


@pytest.mark.slow
def test_same_seed_in_one_batch_gives_identical_runs(seed_training):
    """Runs never interact: runs 0 and 3 (same seed, different positions/devices) agree bit for bit."""
    states, metrics = seed_training
    assert_trees_equal(run_slice(states, 0), run_slice(states, 3))
    assert_trees_equal(run_slice(metrics, 0), run_slice(metrics, 3))


@pytest.mark.slow
def test_same_seed_reproduces_bit_for_bit(seed_training):
    states, metrics = seed_training
    # A freshly built program (new closures, traced and compiled again) from fresh inputs.
    init, chunk = make_batched(SEED_SPEC)
    runs = seed_runs()
    fresh, fresh_metrics = chunk(init(runs), runs, 0, SEED_SPEC.n_episodes)
    assert_trees_equal(states, jax.device_get(fresh))
    assert_trees_equal(metrics, jax.device_get(fresh_metrics))


@pytest.mark.slow
def test_training_in_chunks_equals_one_chunk(seed_training):
    """2 + 2 episodes == 4 episodes, bit for bit (state and per-episode metrics): resume is exact."""
    states, metrics = seed_training
    chunked_states, chunked_metrics = train_runs(SEED_SPEC, seed_runs(), chunks=(2, 2))
    assert_trees_equal(states, chunked_states)
    assert_trees_equal(metrics, chunked_metrics)


@pytest.mark.slow
def test_runs_trained_in_sequential_groups_match_runs_trained_at_once(monkeypatch):
    """The path a device takes with more than _GROUP_MAX runs (lax.map over groups) changes no number."""
    import jaxrl_delay.learn.trainer as train_module

    seeds = SEEDS * 2  # 8 runs: 4 per device with 2 devices, 8 with one
    env_params = P.params_for([11] * len(seeds))
    runs = make_runs(env_params, [targets.one_step(0.5, 2)] * len(seeds), seeds)

    def trained():
        init, chunk = make_batched(SEED_SPEC)  # a fresh trace: _groups is read while tracing
        return jax.device_get(chunk(init(runs), runs, 0, SEED_SPEC.n_episodes))

    at_once = trained()
    monkeypatch.setattr(train_module, "_GROUP_MAX", 2)
    assert train_module._groups(len(seeds) // N_DEVICES) >= 2
    grouped = trained()
    for a, b in zip(leaves(at_once), leaves(grouped)):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(at_once[0].replay.actions, grouped[0].replay.actions)


@pytest.mark.slow
def test_replay_holds_the_episodes_as_played(seed_training):
    """Alignment of (s_t, a_t, r_t, s_{t+1}) as stored by the trainer, checked against the env.

    MatchCueEnv: s_t = one_hot(cue_t), r_t = +1 if a_t == cue_t else -1; one-step targets at
    gamma 0.5 store partial_return = r_t, bootstrap index t + 1 and weight 0.5 at every step
    (the time-limit step included). 4 episodes in 3 slots: slot 0 holds episode 3.
    """
    states, metrics = seed_training
    T = SEED_ENV.episode_steps
    cues = np.asarray(jax.vmap(lambda t: P.cue(P.ProbeParams(seed=jnp.uint32(11)), t))(jnp.arange(T + 1)))
    rb = states.replay
    assert np.all(rb.count == 4)
    for run in range(len(SEEDS)):
        for slot, episode in [(0, 3), (1, 1), (2, 2)]:
            np.testing.assert_array_equal(rb.obs[run, slot], CUE_OBS[cues])
            actions = rb.actions[run, slot]
            rewards = np.where(actions == cues[:T], 1.0, -1.0)
            # The reward part goes through a float32 FFT: equal to ~1e-7.
            np.testing.assert_allclose(rb.partial_return[run, slot], rewards, atol=1e-5)
            np.testing.assert_array_equal(rb.bootstrap_index[run, slot], np.arange(1, T + 1))
            np.testing.assert_array_equal(rb.bootstrap_weight[run, slot], np.float32(0.5))
            assert metrics["mean_reward"][run, episode] == pytest.approx(rewards.mean())
            assert metrics["return"][run, episode] == pytest.approx(rewards.sum())
    # Per-episode metrics: epsilon follows the schedule; no loss before learning starts.
    want_eps = [float(dqn.epsilon(SEED_SPEC.agent, e, SEED_SPEC.n_episodes)) for e in range(4)]
    np.testing.assert_allclose(metrics["epsilon"], np.broadcast_to(want_eps, (len(SEEDS), 4)), rtol=1e-6)
    assert np.all(np.isnan(metrics["loss"][:, 0])) and np.all(np.isfinite(metrics["loss"][:, 1:]))


def test_pad_runs_repeats_the_last_run():
    runs = make_runs(P.params_for([1, 2]), [targets.one_step(0.5, 2)] * 2, [7, 8])
    runs3 = jax.tree.map(lambda x: x[:1], runs)
    runs3 = jax.tree.map(lambda a, b: jnp.concatenate([a, b, b]), runs3, jax.tree.map(lambda x: x[1:], runs))
    padded, n = pad_runs(runs3, 4)
    assert n == 3
    np.testing.assert_array_equal(np.asarray(padded.seed), [7, 8, 8, 8])
    same, n = pad_runs(runs, 2)
    assert n == 2 and np.asarray(same.seed).shape == (2,)


# --------------------------------------------------------------------------
# Delayed credit assignment
# --------------------------------------------------------------------------

DELAY = 8


@pytest.mark.slow
def test_delay_aware_target_learns_a_delayed_effect_that_one_step_dqn_misses():
    """Action-effect delay d = 8 (DelayedCueEnv, 128-step episodes, 20 episodes, 4 seeds).

    The reward r_{t+d} pays for matching the cue at t; the observation is the current cue
    only. The delay-aware target ``y_t = r_{t+d} + g^(d+1) max_a Q(s_{t+d+1}, a)``
    (make_spec with w[d] = 1, k = d + 1) sees the action's own reward, so its Q*-gap between
    matching and not is 1. The one-step target ``r_t + g max_a Q(s_{t+1}, a)`` never sees
    it: r_t pays for the action d steps earlier, and the next observation carries nothing
    about the action just taken, so under the (uniformly random) behaviour policy its
    target is independent of a_t and its Q-gap is zero at the fixed point. Even with the
    pending actions observed, one-step credit would reach the action only through d
    bootstraps, weight g^d = 0.5^8 = 0.004, far below the fitting noise. Its greedy action
    is then decided by noise (chance: mean reward 1/2).

    Exploration is uniform (epsilon = 1). With a decaying epsilon, one-step DQN partly
    "solves" this probe by a confound: episodes (and stretches) where the greedy policy is
    right have both more matching actions and, d steps later, more reward, so matching
    correlates with r_t in the replay. Uniform exploration removes that.

    Measured (seeds 0-3): delay-aware gap 0.92-0.96, greedy reward 1.0 on every seed;
    one-step |gap| <= 0.06, greedy reward 1.0, 0.46, 0.50, 1.0 (chance, by seed).
    Over 24 seeds tried: delay-aware gap >= 0.89, one-step |gap| <= 0.06.
    """
    g = 0.5
    env = P.DelayedCueEnv(episode_steps=128, delay=DELAY)
    agent = probe_agent(gamma=g, hidden=(32, 32), train_every=2)
    spec = TrainSpec(env=env, agent=agent, n_episodes=20)
    l_max = 16
    one = targets.one_step(g, l_max)
    w = np.zeros(DELAY + 1)
    w[DELAY] = 1.0
    aware = targets.make_spec(w, DELAY + 1, g ** (DELAY + 1), l_max)
    seeds = [0, 1, 2, 3]
    n = len(seeds)
    runs = make_runs(P.params_for(seeds + seeds), [one] * n + [aware] * n, seeds + seeds)
    states, _ = train_runs(spec, runs)

    q = np.asarray(P.batched_q(spec.learner.network, states.learner.params, CUE_OBS))  # (runs, cue, action)
    gap = 0.5 * ((q[:, 0, 0] - q[:, 0, 1]) + (q[:, 1, 1] - q[:, 1, 0]))  # Q(match) - Q(miss)
    rewards = np.asarray(P.batched_greedy_rewards(env, spec.learner.network, states.learner.params, runs.env))
    greedy = rewards[:, DELAY:].mean(axis=1)  # from the first step an action can pay
    print("delayed probe gap one-step:", gap[:n].round(3).tolist(), "delay-aware:", gap[n:].round(3).tolist())
    print("delayed probe greedy reward one-step:", greedy[:n].round(3).tolist(),
          "delay-aware:", greedy[n:].round(3).tolist())

    # The delay-aware target: Q*-gap 1 (to 30 %), both cues the right way, greedy policy optimal.
    assert np.all(gap[n:] > 0.7)
    assert np.all(q[n:, 0, 0] > q[n:, 0, 1]) and np.all(q[n:, 1, 1] > q[n:, 1, 0])
    assert np.all(greedy[n:] >= 0.95)
    # One-step: no usable gap (Q-gap at the fixed point is 0; measured noise <= 0.06).
    assert np.abs(gap[:n]).max() < 0.2
    assert np.abs(gap[:n]).mean() < 0.1
    assert gap[n:].min() > 4 * np.abs(gap[:n]).max()
    assert greedy[:n].mean() < greedy[n:].mean()


# --------------------------------------------------------------------------
# The real structural environment: it trains, and many runs compile once
# --------------------------------------------------------------------------

_TRACES = {"step": 0}


def _counting_env_class():
    from jaxrl_delay.envs.discrete import DiscreteForces

    @dataclasses.dataclass(frozen=True)
    class CountingEnv(DiscreteForces):
        """The structural env with force levels, counting how often ``step`` is traced."""

        def step(self, key, state, action, params):
            _TRACES["step"] += 1
            return super().step(key, state, action, params)

    return CountingEnv


@pytest.mark.slow
def test_structural_env_trains_finitely_and_runs_compile_once():
    from jaxrl_delay.envs import response_filter
    from jaxrl_delay.envs.structural import EnvConfig, make_env, make_params, stack_params
    from jaxrl_delay.physics.ground_motion import default_motion, fit_length
    from jaxrl_delay.physics.presets import preset

    structure = preset("paper_matched")
    motion = default_motion()
    motion = fit_length(motion, int(round(4.0 / motion.dt)) + 1)  # 4 s
    config = EnvConfig(episode_steps=400, d_max_steps=50)
    env = _counting_env_class()(make_env(structure, config).env, n_actions=len(config.levels))
    delays = [0, 10, 50]
    params = {d: make_params(structure, motion, config, delay_s=d * config.control_dt) for d in delays}
    filters = {d: response_filter.build_filter(env, params[d]) for d in delays}
    l_max = max(f.length for f in filters.values())  # ~920 > episode length: cut windows everywhere
    gamma = 0.99
    env_list, spec_list, names = [], [], []
    for d in delays:
        f = filters[d]
        assert f.start_index == d
        for name, spec in [
            ("one_step", targets.one_step(gamma, l_max)),
            ("filtered", targets.filtered(f.weights, l_max, "after_cut", after_cut_value=f.after_cut_value, scale="sum")),
        ]:
            env_list.append(params[d])
            spec_list.append(spec)
            names.append((d, name))
    seeds = [0] * len(names)
    runs = make_runs(stack_params(env_list), spec_list, seeds)
    agent = dqn.DQNConfig(gamma=gamma, train_every=4, batch_size=32, buffer_transitions=4000,
                          epsilon_start=1.0, epsilon_end=0.1)
    spec = TrainSpec(env=env, agent=agent, n_episodes=4)
    init, chunk = make_batched(spec)

    _TRACES["step"] = 0
    states = init(runs)
    states, m1 = chunk(states, runs, 0, 2)
    traced = _TRACES["step"]
    assert traced >= 1
    states, m2 = chunk(states, runs, 2, 2)
    jax.block_until_ready(states)
    assert _TRACES["step"] == traced, "the second chunk retraced"
    assert chunk.jitted._cache_size() == 1 and init._cache_size() == 1

    metrics = jax.device_get(jax.tree.map(lambda a, b: jnp.concatenate([a, b], axis=1), m1, m2))
    for key, value in metrics.items():
        value = np.asarray(value)
        assert value.shape == (len(names), 4), key
        if key in ("loss", "q_mean"):
            assert np.all(np.isnan(value[:, 0])), key  # before learning starts
            assert np.all(np.isfinite(value[:, 1:])), key
        else:
            assert np.all(np.isfinite(value)), key
    for leaf in jax.tree.leaves(jax.device_get(states.learner)):
        assert np.all(np.isfinite(leaf))
    assert np.all(metrics["peak_force"] <= float(np.abs(config.levels).max()) + 1e-3)
    assert np.all(metrics["peak_displacement"] > 0)
    # Episode 0 is played before any update: the method cannot matter yet, the delay does.
    r0 = metrics["mean_reward"][:, 0].reshape(len(delays), 2)
    assert np.all(r0[:, 0] == r0[:, 1])
    assert len(set(r0[:, 0].tolist())) == len(delays)
    # Learning happened: parameters moved from their initial values.
    assert trees_differ(jax.device_get(init(runs).learner.params), jax.device_get(states.learner.params))


# --------------------------------------------------------------------------
# The env contract: per-step keys, termination and truncation
# --------------------------------------------------------------------------


@pytest.mark.slow
def test_a_random_env_gets_fresh_keys_learns_and_its_seeds_reproduce():
    """KeyedCueEnv draws every cue from the key of its step: Q* = +-1 is learned, two trainings
    with the same seeds agree bit for bit, and cue sequences differ across seeds and episodes."""
    spec = TrainSpec(env=P.KeyedCueEnv(episode_steps=32), agent=probe_agent(gamma=0.0), n_episodes=16)
    seeds = [0, 1]
    runs = make_runs(P.params_for(seeds), [targets.one_step(0.0, 2)] * 2, seeds)
    states, metrics = train_runs(spec, runs)
    q = np.asarray(P.batched_q(spec.learner.network, states.learner.params, CUE_OBS))
    assert np.abs(q - np.where(np.eye(2, dtype=bool), 1.0, -1.0)[None]).max() <= 0.15
    again, again_metrics = train_runs(spec, runs, chunks=(5, 11))
    assert_trees_equal(states, again)
    assert_trees_equal(metrics, again_metrics)
    cues = states.replay.obs[..., 1]  # (runs, slots, T + 1)
    assert not np.array_equal(cues[0], cues[1])  # seeds
    assert not np.array_equal(cues[0, 0], cues[0, 1])  # episodes of one run


@pytest.mark.slow
@pytest.mark.parametrize("terminate,q_star", [(True, 1.0), (False, 10.0)])
def test_termination_stops_bootstrapping_and_truncation_bootstraps(terminate, q_star):
    """One step per episode, reward 1, g = 0.9: terminated, Q* = 1; truncated, Q* = 1 / (1 - g) = 10.
    The trainer's time limit (8 steps) is never reached: the env's own flags end each episode."""
    g = 0.9
    spec = TrainSpec(env=P.EndingEnv(terminate=terminate, end_step=1, episode_steps=8),
                     agent=probe_agent(gamma=g, learning_rate=1e-2, batch_size=16), n_episodes=150)
    seeds = [0, 1]
    states, metrics = train_runs(spec, make_runs(P.params_for(seeds), [targets.n_step(3, g, 4)] * 2, seeds))
    q = np.asarray(P.batched_q(spec.learner.network, states.learner.params, [[1.0]]))[:, 0]
    print(f"ending env (terminate={terminate}) Q:", q.round(3).tolist())
    np.testing.assert_allclose(q, q_star, rtol=0.05)
    assert np.all(metrics["length"] == 1)
    assert np.all(metrics["return"] == 1.0) and np.all(metrics["mean_reward"] == 1.0)
    filled = spec.n_episodes  # the ring (1250 slots) has not wrapped
    assert np.all(states.replay.length[:, :filled] == 1) and np.all(states.replay.length[:, filled:] == 0)


def test_padded_run_count_splits_each_devices_share_into_even_groups():
    from jaxrl_delay.learn.trainer import _GROUP_MAX, _groups, padded_run_count

    for n in range(1, 400):
        for devices in (1, 2, 4):
            count = padded_run_count(n, devices)
            share = count // devices
            assert count % devices == 0 and count >= n, (n, devices)
            groups = _groups(share)
            assert share % groups == 0 and share // groups <= _GROUP_MAX, (n, devices, share, groups)
            # The smallest such share: every smaller one would train as one oversized group.
            for smaller in range(-(-n // devices), share):
                assert smaller > _GROUP_MAX and smaller // _groups(smaller) > _GROUP_MAX, (n, devices, smaller)
    assert padded_run_count(165, 2) == 168  # 83 per device (prime) -> 84 = 6 groups of 14
