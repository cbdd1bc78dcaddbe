"""Tiny probe environments with known optimal Q-values, for testing the learner.

Each probe implements the env contract (:class:`jaxrl_delay.envs.contract.Environment`): a
frozen, hashable dataclass with ``episode_steps``, ``n_actions`` and ``observation_size``, and
pure functions ``reset(key, params) -> (obs, state)`` and
``step(key, state, action, params) -> (obs, state, reward, terminated, truncated, info)``. None
has the optional ``step_metrics`` hook, so every test here also checks that the trainer runs an
env without it.

Most probes are deterministic given ``params.seed`` (they ignore the key): every episode of one
run sees the same cue sequence, and different runs (seeds) see different ones. ``KeyedCueEnv``
draws its cues from the per-step keys instead, and ``EndingEnv`` ends its episodes early, by
termination or by truncation.

Cues are one-hot vectors ``[1, 0]`` (cue 0) and ``[0, 1]`` (cue 1); action ``a`` "matches"
cue ``c`` when ``a == c``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ProbeParams:
    seed: jnp.ndarray  # uint32: drives the pseudo-random cue sequence


@struct.dataclass
class ProbeState:
    t: jnp.ndarray  # int32 step index
    pending: jnp.ndarray  # float32: NextStepRewardEnv's reward in flight
    hits: jnp.ndarray  # (max(delay, 1),) float32 ring: DelayedCueEnv's rewards in flight


def params_for(seeds) -> ProbeParams:
    """Stacked ProbeParams, one per seed (leading run axis)."""
    return ProbeParams(seed=jnp.asarray(seeds, jnp.uint32))


def cue(params: ProbeParams, t):
    """The pseudo-random cue bit (int32 0/1) shown at step ``t``."""
    key = jax.random.fold_in(jax.random.PRNGKey(params.seed), t)
    return jax.random.bernoulli(key).astype(jnp.int32)


def one_hot(c):
    return jax.nn.one_hot(c, 2, dtype=jnp.float32)


def _fresh_state(size=1):
    return ProbeState(
        t=jnp.zeros((), jnp.int32),
        pending=jnp.zeros((), jnp.float32),
        hits=jnp.zeros((size,), jnp.float32),
    )


def _no_end():
    return jnp.zeros((), bool)


@dataclasses.dataclass(frozen=True)
class ConstantRewardEnv:
    """One constant observation, reward 1 for every action.

    With discount ``g`` and bootstrapping through the time limit, ``Q*(s, a) = 1 / (1 - g)``
    for every action (10 at g = 0.9). An n-step target (w_j = g^j, w_boot = g^n) has the same
    fixed point, also in the steps whose window the time limit cuts.
    """

    episode_steps: int = 32
    n_actions: int = 2
    observation_size: int = 1

    def observation(self, state, params):
        return jnp.ones((1,), jnp.float32)

    def reset(self, key, params):
        state = _fresh_state()
        return self.observation(state, params), state

    def step(self, key, state, action, params):
        state = state.replace(t=state.t + 1)
        truncated = state.t >= self.episode_steps
        return self.observation(state, params), state, jnp.ones((), jnp.float32), _no_end(), truncated, {}



@dataclasses.dataclass(frozen=True)
class MatchCueEnv:
    """A random cue in {0, 1}; reward +1 if the action matches it, else -1.

    The next cue is independent of the action, so at discount 0, ``Q*(c, a) = +1`` if
    ``a == c`` else ``-1``.
    """

    episode_steps: int = 32
    n_actions: int = 2
    observation_size: int = 2

    def observation(self, state, params):
        return one_hot(cue(params, state.t))

    def reset(self, key, params):
        state = _fresh_state()
        return self.observation(state, params), state

    def step(self, key, state, action, params):
        reward = jnp.where(action == cue(params, state.t), 1.0, -1.0).astype(jnp.float32)
        state = state.replace(t=state.t + 1)
        truncated = state.t >= self.episode_steps
        return self.observation(state, params), state, reward, _no_end(), truncated, {}



@dataclasses.dataclass(frozen=True)
class NextStepRewardEnv:
    """Two-step consequence: an action's reward is paid one step later.

    The observation is ``[one_hot(cue_t), p_t]``, where ``p_t`` is the reward in flight: +1 if
    the previous action matched the previous cue, -1 if not (0 at the first step). The reward
    at step t is ``p_t``; the action at t sets ``p_{t+1}``. The state is Markov, so with
    discount g::

        V*(c, p)    = p + g / (1 - g)                 (always match from now on)
        Q*(c, p, a) = p + g * (+1 if a == c else -1) + g^2 / (1 - g)

    At g = 0.5: ``Q* = p + 0.5 * (+-1) + 0.5``; the matching action is worth 2 g = 1 more.
    """

    episode_steps: int = 32
    n_actions: int = 2
    observation_size: int = 3

    def observation(self, state, params):
        return jnp.concatenate([one_hot(cue(params, state.t)), state.pending[None]])

    def reset(self, key, params):
        state = _fresh_state()
        return self.observation(state, params), state

    def step(self, key, state, action, params):
        reward = state.pending
        hit = jnp.where(action == cue(params, state.t), 1.0, -1.0).astype(jnp.float32)
        state = state.replace(t=state.t + 1, pending=hit)
        truncated = state.t >= self.episode_steps
        return self.observation(state, params), state, reward, _no_end(), truncated, {}


    @staticmethod
    def q_star(c, p, a, gamma):
        return p + gamma * (1.0 if a == c else -1.0) + gamma**2 / (1.0 - gamma)


@dataclasses.dataclass(frozen=True)
class DelayedCueEnv:
    """Action-effect delay of ``delay`` steps: the reward at t pays for the action at t - d.

    The observation is ``one_hot(cue_t)`` only; nothing about the actions in flight. The
    reward at step t is 1 if ``a_{t-d} == cue_{t-d}`` else 0 (0 for t < d). The best policy
    matches every cue and earns 1 per step from step d on; a policy blind to the cue earns
    1/2 on average.
    """

    episode_steps: int = 128
    delay: int = 8
    n_actions: int = 2
    observation_size: int = 2

    def observation(self, state, params):
        return one_hot(cue(params, state.t))

    def reset(self, key, params):
        state = _fresh_state(max(self.delay, 1))
        return self.observation(state, params), state

    def step(self, key, state, action, params):
        hit = (action == cue(params, state.t)).astype(jnp.float32)
        if self.delay == 0:
            reward, hits = hit, state.hits
        else:
            slot = state.t % self.delay
            reward = state.hits[slot]  # written d steps ago (zero before that)
            hits = state.hits.at[slot].set(hit)
        state = state.replace(t=state.t + 1, hits=hits)
        truncated = state.t >= self.episode_steps
        return self.observation(state, params), state, reward, _no_end(), truncated, {}



def greedy_rewards(env, network, net_params, env_params):
    """Rewards (T,) of one greedy rollout (no exploration) of one run."""
    obs, state = env.reset(None, env_params)

    def body(carry, _):
        obs, state = carry
        action = jnp.argmax(network.apply(net_params, obs))
        obs, state, reward, _, _, _ = env.step(None, state, action, env_params)
        return (obs, state), reward

    _, rewards = jax.lax.scan(body, (obs, state), None, length=env.episode_steps)
    return rewards


def batched_greedy_rewards(env, network, net_params, env_params):
    """Greedy rollout rewards (runs, T) for stacked params."""
    fn = jax.jit(jax.vmap(lambda p, e: greedy_rewards(env, network, p, e)))
    return fn(net_params, env_params)


def batched_q(network, net_params, obs):
    """Q-values (runs, n_obs, n_actions) of every run's network at the probe observations ``obs``."""
    obs = jnp.asarray(obs, jnp.float32)
    return jax.vmap(lambda p: network.apply(p, obs))(net_params)


@struct.dataclass
class KeyedCueState:
    cue: jnp.ndarray  # int32 0/1


@dataclasses.dataclass(frozen=True)
class KeyedCueEnv:
    """MatchCueEnv with its randomness from the keys the trainer passes: a fresh cue from every
    reset and step key, so cue sequences differ between episodes and between seeds.

    Reward +1 if the action matches the cue shown, else -1; at discount 0, ``Q*(c, a) = +-1``.
    """

    episode_steps: int = 32
    n_actions: int = 2
    observation_size: int = 2

    def reset(self, key, params):
        c = jax.random.bernoulli(key).astype(jnp.int32)
        return one_hot(c), KeyedCueState(cue=c)

    def step(self, key, state, action, params):
        reward = jnp.where(action == state.cue, 1.0, -1.0).astype(jnp.float32)
        c = jax.random.bernoulli(key).astype(jnp.int32)
        return one_hot(c), KeyedCueState(cue=c), reward, _no_end(), _no_end(), {}


@struct.dataclass
class EndingState:
    t: jnp.ndarray  # int32


@dataclasses.dataclass(frozen=True)
class EndingEnv:
    """One constant observation and reward 1; the episode ends after ``end_step`` steps, by
    termination (``terminate=True``) or by truncation, well before the trainer's time limit.

    With ``end_step = 1``: terminated, the target never bootstraps and ``Q* = 1``; truncated, it
    bootstraps from the same observation and ``Q* = 1 / (1 - g)`` (10 at g = 0.9).
    """

    terminate: bool = True
    end_step: int = 1
    episode_steps: int = 8
    n_actions: int = 2
    observation_size: int = 1

    def reset(self, key, params):
        return jnp.ones((1,), jnp.float32), EndingState(t=jnp.zeros((), jnp.int32))

    def step(self, key, state, action, params):
        t = state.t + 1
        end = t == self.end_step
        terminated = end & self.terminate
        truncated = end & (not self.terminate)
        return jnp.ones((1,), jnp.float32), EndingState(t=t), jnp.ones((), jnp.float32), terminated, truncated, {}
