"""TD3 and SAC under the learner contract: each update against a plain reference update written
here, the contract's checks, and probe envs with known optimal actions and values."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
from flax import struct
from jax.scipy.stats import norm

from jaxrl_delay.learn import contract, replay, targets
from jaxrl_delay.learn.dqn import DQNConfig
from jaxrl_delay.learn.sac import SACConfig, SACLearner
from jaxrl_delay.learn.td3 import TD3Config, TD3Learner
from jaxrl_delay.learn.trainer import RunParams, TrainSpec, make_batched

OBS, ACT, T = 3, 2, 8


def random_replay(seed: int):
    """Two full episodes of random observations, actions in [-1, 1], partial returns and bootstrap
    rows/weights: what the trainer's replay holds, filled by hand."""
    rng = np.random.default_rng(seed)
    buf = replay.init(2, T, OBS, action_shape=(ACT,), action_dtype=jnp.float32)
    for _ in range(2):
        buf = replay.add_episode(
            buf, jnp.asarray(rng.normal(size=(T + 1, OBS)), jnp.float32),
            jnp.asarray(rng.uniform(-1, 1, size=(T, ACT)), jnp.float32),
            jnp.asarray(rng.normal(size=T), jnp.float32),
            jnp.asarray(np.minimum(np.arange(T) + rng.integers(1, 4, size=T), T), jnp.int32),
            jnp.asarray(rng.uniform(0, 1, size=T), jnp.float32))
    index = jnp.asarray(rng.integers(0, 2 * T, size=16), jnp.int32)
    return buf, index


def plain_batch(buf, index):
    """The sampled transitions read straight from the episode arrays (not through read_batch)."""
    e, t = np.asarray(index) // T, np.asarray(index) % T
    obs, boot_rows = np.asarray(buf.obs), np.asarray(buf.bootstrap_index)
    return (obs[e, t], np.asarray(buf.actions)[e, t], np.asarray(buf.partial_return)[e, t],
            np.asarray(buf.bootstrap_weight)[e, t], obs[e, boot_rows[e, t]])


def adam_step(lr, grads, opt_state, params):
    updates, opt_state = optax.adam(lr).update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state


def assert_trees_close(got, want, rtol=2e-5, atol=1e-6):
    jax.tree.map(lambda g, w: np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=rtol, atol=atol),
                 got, want)


def perturbed(learner, state, key):
    """The state with its target networks moved off the online ones (as after some training)."""
    noisy = jax.tree.map(lambda x: x + 0.05 * jax.random.normal(key, x.shape), state.target_params)
    return state.replace(target_params=noisy)


@pytest.mark.parametrize("number", [0, 1])
def test_td3_update_matches_a_plain_reference(number):
    """One critic step on the twin-min target with target policy smoothing; the actor and the
    targets' Polyak step only on every policy_delay-th update (number 0: yes, 1: no)."""
    cfg = TD3Config(hidden=(16, 16), learning_rate=1e-2, batch_size=16, tau=0.1)
    learner = TD3Learner(cfg, ACT)
    state = perturbed(learner, learner.init(jax.random.PRNGKey(0), OBS), jax.random.PRNGKey(5))
    buf, index = random_replay(1)
    key = jax.random.PRNGKey(7)
    got, loss, q = jax.jit(learner.update, static_argnums=())(state, None, buf, index, key, jnp.int32(number))

    obs, act, partial, weight, boot = plain_batch(buf, index)
    a_next = learner.actor.apply(state.target_params["actor"], boot)
    noise = np.clip(cfg.target_noise * np.asarray(jax.random.normal(key, a_next.shape)), -cfg.noise_clip, cfg.noise_clip)
    q1t, q2t = learner.critic.apply(state.target_params["critic"], boot, np.clip(a_next + noise, -1, 1))
    y = partial + weight * np.minimum(q1t, q2t)

    def critic_loss(p):
        q1, q2 = learner.critic.apply(p, obs, act)
        return jnp.mean((q1 - y) ** 2) + jnp.mean((q2 - y) ** 2)

    critic, critic_opt = adam_step(cfg.learning_rate, jax.grad(critic_loss)(state.params["critic"]),
                                   state.opt_state["critic"], state.params["critic"])
    np.testing.assert_allclose(loss, critic_loss(state.params["critic"]), rtol=1e-5)
    np.testing.assert_allclose(q, np.mean(learner.critic.apply(state.params["critic"], obs, act)[0]), rtol=1e-5)
    assert_trees_close(got.params["critic"], critic)
    assert_trees_close(got.opt_state["critic"], critic_opt)
    if number % cfg.policy_delay:
        assert_trees_close(got.params["actor"], state.params["actor"], rtol=0, atol=0)
        assert_trees_close(got.target_params, state.target_params, rtol=0, atol=0)
        return

    def actor_loss(p):
        return -jnp.mean(learner.critic.apply(critic, obs, learner.actor.apply(p, obs))[0])

    actor, _ = adam_step(cfg.learning_rate, jax.grad(actor_loss)(state.params["actor"]), state.opt_state["actor"],
                         state.params["actor"])
    assert_trees_close(got.params["actor"], actor)
    want_targets = jax.tree.map(lambda t, o: (1 - cfg.tau) * t + cfg.tau * o, state.target_params,
                                {"actor": actor, "critic": critic})
    assert_trees_close(got.target_params, want_targets)


@pytest.mark.parametrize("learn_temperature", [True, False])
def test_sac_update_matches_a_plain_reference(learn_temperature):
    """Critic step on the soft-value target, actor step on alpha log pi - min Q under the new
    critic, the temperature step towards -action_dim, and the critic targets' Polyak step."""
    cfg = SACConfig(hidden=(16, 16), learning_rate=1e-2, batch_size=16, tau=0.1, init_temperature=0.3,
                    learn_temperature=learn_temperature)
    learner = SACLearner(cfg, ACT)
    state = perturbed(learner, learner.init(jax.random.PRNGKey(1), OBS), jax.random.PRNGKey(6))
    buf, index = random_replay(2)
    key = jax.random.PRNGKey(9)
    got, loss, _ = jax.jit(learner.update)(state, None, buf, index, key, jnp.int32(0))

    obs, act, partial, weight, boot = plain_batch(buf, index)
    target_key, actor_key = jax.random.split(key)
    alpha = np.exp(float(state.params["log_temperature"]))

    def sample(actor_params, x, noise):
        mean, log_std = learner.actor.apply(actor_params, x)
        u = mean + jnp.exp(log_std) * noise
        log_prob = norm.logpdf(u, mean, jnp.exp(log_std)) - jnp.log(1 - jnp.tanh(u) ** 2)
        return jnp.tanh(u), jnp.sum(log_prob, axis=-1)

    a_next, logp_next = sample(state.params["actor"], boot, jax.random.normal(target_key, (len(boot), ACT)))
    q1t, q2t = learner.critic.apply(state.target_params["critic"], boot, a_next)
    y = partial + weight * (np.minimum(q1t, q2t) - alpha * logp_next)

    def critic_loss(p):
        q1, q2 = learner.critic.apply(p, obs, act)
        return jnp.mean((q1 - y) ** 2) + jnp.mean((q2 - y) ** 2)

    critic, _ = adam_step(cfg.learning_rate, jax.grad(critic_loss)(state.params["critic"]),
                          state.opt_state["critic"], state.params["critic"])
    np.testing.assert_allclose(loss, critic_loss(state.params["critic"]), rtol=1e-4)
    assert_trees_close(got.params["critic"], critic, rtol=1e-4, atol=1e-5)
    noise = jax.random.normal(actor_key, (len(obs), ACT))

    def actor_loss(p):
        a, logp = sample(p, obs, noise)
        return jnp.mean(alpha * logp - jnp.minimum(*learner.critic.apply(critic, obs, a)))

    actor, _ = adam_step(cfg.learning_rate, jax.grad(actor_loss)(state.params["actor"]), state.opt_state["actor"],
                         state.params["actor"])
    assert_trees_close(got.params["actor"], actor, rtol=1e-4, atol=1e-5)
    _, logp = sample(state.params["actor"], obs, noise)
    log_t = state.params["log_temperature"]
    if learn_temperature:
        grad = -np.mean(np.asarray(logp) - ACT)  # d/dlog_t of -mean(log_t * (log pi + target)), target = -ACT
        log_t, _ = adam_step(cfg.learning_rate, jnp.float32(grad), state.opt_state["log_temperature"], log_t)
    np.testing.assert_allclose(got.params["log_temperature"], log_t, rtol=1e-5, atol=1e-6)
    assert_trees_close(got.target_params["critic"],
                       jax.tree.map(lambda t, o: (1 - cfg.tau) * t + cfg.tau * o, state.target_params["critic"], critic),
                       rtol=1e-4, atol=1e-5)


# --------------------------------------------------------------------------- probe envs


@struct.dataclass
class CueState:
    cue: jnp.ndarray  # float32: -1 or +1
    t: jnp.ndarray


@dataclasses.dataclass(frozen=True)
class TargetActionEnv:
    """A fresh cue c in {-1, +1} every step (from the step's key); reward -(a - 0.5 c)^2 for the
    one action entry. At discount 0, ``Q*(c, a) = -(a - 0.5 c)^2``: the optimal action is 0.5 c,
    inside the box, and its value 0."""

    episode_steps: int = 32
    action_dim: int = 1
    observation_size: int = 1

    def _cue(self, key):
        return jnp.where(jax.random.bernoulli(key), 1.0, -1.0).astype(jnp.float32)

    def reset(self, key, params):
        c = self._cue(key)
        return c[None], CueState(cue=c, t=jnp.zeros((), jnp.int32))

    def step(self, key, state, action, params):
        reward = -(action[0] - 0.5 * state.cue) ** 2
        c, t = self._cue(key), state.t + 1
        return c[None], CueState(cue=c, t=t), reward, jnp.zeros((), bool), t >= self.episode_steps, {}


@dataclasses.dataclass(frozen=True)
class ConstantRewardBoxEnv:
    """Reward 1 for every action; with discount g and bootstrapping through the time limit,
    ``Q*(s, a) = 1 / (1 - g)`` for every action (5 at g = 0.8)."""

    episode_steps: int = 16
    action_dim: int = 1
    observation_size: int = 1

    def reset(self, key, params):
        return jnp.ones((1,), jnp.float32), jnp.zeros((), jnp.int32)

    def step(self, key, state, action, params):
        t = state + 1
        return jnp.ones((1,), jnp.float32), t, jnp.ones((), jnp.float32), jnp.zeros((), bool), \
            t >= self.episode_steps, {}


def train(spec: TrainSpec, method, seeds=(0, 1)):
    runs = RunParams(env=jnp.zeros((len(seeds),)), target=targets.stack([method] * len(seeds)),
                     seed=jnp.asarray(seeds, jnp.uint32))
    init, chunk = make_batched(spec, jax.local_devices()[:1])
    state, metrics = chunk(init(runs), runs, 0, spec.n_episodes)
    return state, jax.tree.map(np.asarray, metrics)


LEARNERS = {
    "td3": (TD3Learner, TD3Config(hidden=(32, 32), learning_rate=3e-3, batch_size=64, gamma=0.0,
                                  exploration_noise=0.3, buffer_transitions=2000)),
    "sac": (SACLearner, SACConfig(hidden=(32, 32), learning_rate=3e-3, batch_size=64, gamma=0.0,
                                  buffer_transitions=2000, init_temperature=0.05, learn_temperature=False)),
}


@pytest.mark.parametrize("name", sorted(LEARNERS))
@pytest.mark.slow
def test_probe_optimal_action_depends_on_the_observation(name):
    """Both learners find a* = 0.5 c for each cue c (to 0.1) and its value Q* = 0 (to 0.03)."""
    kind, cfg = LEARNERS[name]
    spec = TrainSpec(env=TargetActionEnv(), agent=cfg, n_episodes=40)
    state, metrics = train(spec, targets.one_step(0.0, 1))
    learner = spec.learner
    cues = jnp.array([[-1.0], [1.0]])
    for run in range(2):
        params = jax.tree.map(lambda x: x[run], state.learner.params)
        actions = np.asarray(jax.vmap(lambda o: learner.greedy(params, o))(cues))[:, 0]
        print(name, "greedy actions at c = -1, +1:", actions.round(3))
        np.testing.assert_allclose(actions, [-0.5, 0.5], atol=0.1)
        q1, q2 = learner.critic.apply(params["critic"], cues, jnp.asarray(actions)[:, None])
        np.testing.assert_allclose(np.minimum(q1, q2), 0.0, atol=0.03)
    assert np.all(metrics["random_actions"][:, 0] == 1) and np.all(metrics["random_actions"][:, 1:] == 0)


@pytest.mark.parametrize("name", sorted(LEARNERS))
@pytest.mark.slow
def test_probe_value_through_the_time_limit(name):
    """Q* = 1 / (1 - 0.8) = 5 for every action, to 5 %, with a one-step and a 3-step target: the
    bootstrap value V is the learner's own, the targets' weights the trainer's."""
    kind, cfg = LEARNERS[name]
    # A faster Polyak step (0.05): the value converges in fewer updates (the target lags by about 1 / tau).
    cfg = dataclasses.replace(cfg, gamma=0.8, tau=0.05, **({"init_temperature": 1e-4} if name == "sac" else {}))
    spec = TrainSpec(env=ConstantRewardBoxEnv(), agent=cfg, n_episodes=60)
    learner = spec.learner
    for method in (targets.one_step(0.8, 3), targets.n_step(3, 0.8, 3)):
        state, _ = train(spec, method, seeds=(0,))
        params = jax.tree.map(lambda x: x[0], state.learner.params)
        actions = jnp.linspace(-1, 1, 5)[:, None]
        q1, q2 = learner.critic.apply(params["critic"], jnp.ones((5, 1)), actions)
        np.testing.assert_allclose(np.minimum(q1, q2), 5.0, rtol=0.05)


def test_learner_and_env_kinds_must_match():
    with pytest.raises(ValueError, match="agent: td3 needs continuous actions"):
        TrainSpec(env=_DiscreteEnv(), agent=TD3Config(), n_episodes=1)
    with pytest.raises(ValueError, match="agent: dqn picks one of n discrete actions"):
        TrainSpec(env=TargetActionEnv(), agent=DQNConfig(), n_episodes=1)


@dataclasses.dataclass(frozen=True)
class _DiscreteEnv:
    episode_steps: int = 4
    n_actions: int = 2
    observation_size: int = 1

    def reset(self, key, params):
        return jnp.zeros((1,)), jnp.zeros(())

    def step(self, key, state, action, params):
        return jnp.zeros((1,)), state, jnp.zeros(()), jnp.zeros((), bool), jnp.zeros((), bool), {}


def test_learners_follow_the_contract():
    for learner in (TD3Learner(TD3Config(), 1), SACLearner(SACConfig(), 1)):
        assert isinstance(learner, contract.Learner) and isinstance(learner, contract.CanAbstain)


def test_config_refusals_name_the_field():
    with pytest.raises(ValueError, match="agent.tau"):
        TD3Config(tau=0.0)
    with pytest.raises(ValueError, match="agent.policy_delay"):
        TD3Config(policy_delay=0)
    with pytest.raises(ValueError, match="agent.init_temperature"):
        SACConfig(init_temperature=-1.0)


# --------------------------------------------------------------------------- BPQL


def uncut_replay(steps: int, offset: int, seed: int = 3, segment: bool = False):
    """Two slots whose every bootstrap row is the uncut window's (time t + offset), observations that
    carry their row number in entry 0."""
    rng = np.random.default_rng(seed)
    rows = replay.slot_rows(steps, segment)
    buf = replay.init(2, steps, OBS, action_shape=(ACT,), action_dtype=jnp.float32, segments=segment)
    for e in range(2):
        obs = rng.normal(size=(rows, OBS))
        obs[:, 0] = e * rows + np.arange(rows)
        t = np.arange(steps)
        boot = t + offset + (steps - 1 if segment else 0)
        boot = np.where(t + offset <= steps, boot, -1)  # a window past the slot's end is cut
        buf = replay.add_episode(buf, jnp.asarray(obs, jnp.float32),
                                 jnp.asarray(rng.uniform(-1, 1, size=(steps, ACT)), jnp.float32),
                                 jnp.asarray(rng.normal(size=steps), jnp.float32),
                                 jnp.asarray(np.maximum(boot, 0), jnp.int32),
                                 jnp.asarray(rng.uniform(0, 1, size=steps), jnp.float32))
    return buf


@pytest.mark.parametrize("segment", [False, True])
def test_bpql_reads_the_acted_state_and_the_bootstrap_actor_state(segment):
    """For delay d = 2 and a 1-step shifted target (k = 3): the critic sees s_(t+2), bootstraps at
    s_(t+3) with the actor at x_(t+1); windows the slot's end cuts are left out."""
    from jaxrl_delay.learn.bpql import BPQLConfig, BPQLLearner

    steps, d, k = 8, 2, 3
    buf = uncut_replay(steps, k, segment=segment)
    learner = BPQLLearner(BPQLConfig(hidden=(8,)), ACT, delay_free_size=1, delay_of=lambda p: p)
    index = jnp.arange(2 * steps, dtype=jnp.int32)
    x_now, s_acted, s_boot, x_boot, valid = jax.jit(learner.rows)(buf, index, d, k)
    rows = replay.slot_rows(steps, segment)
    e, t = np.arange(2 * steps) // steps, np.arange(2 * steps) % steps
    np.testing.assert_array_equal(valid, t + k <= steps)
    ok = np.asarray(valid)
    start = e * rows
    np.testing.assert_array_equal(np.asarray(x_now)[:, 0], start + t)
    np.testing.assert_array_equal(np.asarray(s_acted)[ok, 0], (start + t + d)[ok])
    after = steps - 1 if segment else 0  # a segment's bootstrap states are its next-observation rows
    np.testing.assert_array_equal(np.asarray(s_boot)[ok, 0], (start + t + k + after)[ok])
    np.testing.assert_array_equal(np.asarray(x_boot)[ok, 0], (start + t + k - d + after)[ok])
    assert s_acted.shape[1] == 1 and x_now.shape[1] == OBS


def test_bpql_without_delay_is_sac():
    """At delay 0 with a one-step target and the whole observation as the delay-free state, BPQL's
    update is SAC's."""
    from jaxrl_delay.learn.bpql import BPQLConfig, BPQLLearner

    cfg = dict(hidden=(16, 16), learning_rate=1e-2, batch_size=16, tau=0.1, init_temperature=0.3)
    sac = SACLearner(SACConfig(**cfg), ACT)
    bpql = BPQLLearner(BPQLConfig(**cfg), ACT, delay_free_size=OBS, delay_of=lambda p: p)
    state = perturbed(sac, sac.init(jax.random.PRNGKey(1), OBS), jax.random.PRNGKey(6))
    buf = uncut_replay(T, 1)
    index = jnp.asarray(np.random.default_rng(0).integers(0, 2 * T, size=16), jnp.int32)
    key = jax.random.PRNGKey(4)
    want, want_loss, _ = jax.jit(sac.update)(state, None, buf, index, key, jnp.int32(0))
    got, loss, _ = jax.jit(bpql.update)(state, (jnp.int32(0), jnp.int32(1)), buf, index, key, jnp.int32(0))
    np.testing.assert_allclose(loss, want_loss, rtol=1e-5)
    assert_trees_close(got.params, want.params, rtol=1e-5, atol=1e-6)
    assert_trees_close(got.target_params, want.target_params, rtol=1e-5, atol=1e-6)


def test_abstaining_acts_only_where_the_critic_prefers_the_action_by_the_margin():
    from jaxrl_delay.learn.actor_critic import abstaining_action

    action = jnp.array([[0.5], [-0.3], [0.9]])
    q_action, q_zero = jnp.array([-1.0, -2.0, -0.9]), jnp.array([-1.2, -1.9, -1.0])
    got = abstaining_action(action, q_action, q_zero, 0.0)
    np.testing.assert_allclose(got, [[0.5], [0.0], [0.9]])  # the second is worse than zero force
    got = abstaining_action(action, q_action, q_zero, 0.15)  # advantage must exceed 0.15 |Q(0)|
    np.testing.assert_array_equal(got, [[0.5], [0.0], [0.0]])
    np.testing.assert_array_equal(abstaining_action(action, q_action, q_zero, jnp.inf), np.zeros((3, 1)))
