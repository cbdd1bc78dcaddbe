"""Device-resident replay of whole episodes, serving multi-step and filtered targets.

Every episode in this project has the same length T (a time limit), so the buffer keeps
whole episodes in a ring of ``capacity_episodes`` slots. When an episode is added, its
targets' reward part is computed once for all its steps (:func:`targets.episode_targets`),
so a sampled transition carries its partial return, the index of its bootstrap observation
and the bootstrap weight: sampling costs O(batch), whatever the filter's length.

Written here rather than taken from flashbax: flashbax's trajectory buffer serves windows of
consecutive steps, which for a filter thousands of steps long means gathering thousands of
rewards per sample and per update. Precomputing the windowed sums per episode (one FFT) is
what makes long filters cheap, and it needs the episode-shaped layout below.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class EpisodeReplay:
    obs: jnp.ndarray  # (E, T+1, obs_dim) observations s_0..s_T
    actions: jnp.ndarray  # (E, T) int32
    partial_return: jnp.ndarray  # (E, T) weighted reward sum of each step's target
    bootstrap_index: jnp.ndarray  # (E, T) int32 index into obs[e] of the bootstrap state
    bootstrap_weight: jnp.ndarray  # (E, T)
    count: jnp.ndarray  # int32 episodes added so far


def capacity_in_episodes(capacity_transitions: int, episode_steps: int) -> int:
    """Whole episodes that fit in ``capacity_transitions`` (at least one)."""
    return max(1, int(capacity_transitions) // int(episode_steps))


def init(capacity_episodes: int, episode_steps: int, obs_size: int, dtype=jnp.float32) -> EpisodeReplay:
    e, t = capacity_episodes, episode_steps
    return EpisodeReplay(
        obs=jnp.zeros((e, t + 1, obs_size), dtype),
        actions=jnp.zeros((e, t), jnp.int32),
        partial_return=jnp.zeros((e, t), dtype),
        bootstrap_index=jnp.zeros((e, t), jnp.int32),
        bootstrap_weight=jnp.zeros((e, t), dtype),
        count=jnp.zeros((), jnp.int32),
    )


def add_episode(replay: EpisodeReplay, obs, actions, partial_return, bootstrap_index, bootstrap_weight):
    """Write one episode into the oldest slot."""
    slot = replay.count % replay.actions.shape[0]
    put = lambda buf, value: jax.lax.dynamic_update_index_in_dim(buf, value.astype(buf.dtype), slot, 0)  # noqa: E731
    return EpisodeReplay(
        obs=put(replay.obs, obs),
        actions=put(replay.actions, actions),
        partial_return=put(replay.partial_return, partial_return),
        bootstrap_index=put(replay.bootstrap_index, bootstrap_index),
        bootstrap_weight=put(replay.bootstrap_weight, bootstrap_weight),
        count=replay.count + 1,
    )


@struct.dataclass
class Batch:
    obs: jnp.ndarray
    actions: jnp.ndarray
    partial_return: jnp.ndarray
    bootstrap_weight: jnp.ndarray
    bootstrap_obs: jnp.ndarray


def sample(replay: EpisodeReplay, key, batch_size: int) -> Batch:
    """Uniform over the stored transitions (episodes are equally long)."""
    capacity, steps = replay.actions.shape
    filled = jnp.clip(replay.count, 1, capacity)
    key_e, key_t = jax.random.split(key)
    e = jax.random.randint(key_e, (batch_size,), 0, filled)
    t = jax.random.randint(key_t, (batch_size,), 0, steps)
    boot = replay.bootstrap_index[e, t]
    return Batch(
        obs=replay.obs[e, t],
        actions=replay.actions[e, t],
        partial_return=replay.partial_return[e, t],
        bootstrap_weight=replay.bootstrap_weight[e, t],
        bootstrap_obs=replay.obs[e, boot],
    )


# --------------------------------------------------------------------------
# The trainer's fast path (see jaxrl_delay.learn.trainer): a whole episode's samples are drawn at
# once, as flat transition indices ``e * T + t``, and served from tables built once per
# episode. The distribution is that of :func:`sample`: uniform over the stored transitions.
# --------------------------------------------------------------------------


def draw_transitions(replay: EpisodeReplay, key, shape) -> jnp.ndarray:
    """Flat indices ``e * T + t`` (int32, of the given shape), uniform over the filled episodes."""
    capacity, steps = replay.actions.shape
    filled = jnp.clip(replay.count, 1, capacity)
    return jax.random.randint(key, shape, 0, filled * steps)


def batch_at(replay: EpisodeReplay, index) -> Batch:
    """The :class:`Batch` of the flat transition indices ``index`` (as :func:`sample` builds it)."""
    steps = replay.actions.shape[1]
    e, t = index // steps, index % steps
    return Batch(
        obs=replay.obs[e, t],
        actions=replay.actions[e, t],
        partial_return=replay.partial_return[e, t],
        bootstrap_weight=replay.bootstrap_weight[e, t],
        bootstrap_obs=replay.obs[e, replay.bootstrap_index[e, t]],
    )


def flat_obs(replay: EpisodeReplay) -> jnp.ndarray:
    """The observations as one ``(E * (T + 1), obs_dim)`` table."""
    return replay.obs.reshape((-1,) + replay.obs.shape[2:])


def obs_index(replay: EpisodeReplay, index):
    """Row of :func:`flat_obs` holding s_t for the flat transition index ``e * T + t``."""
    return index + index // replay.actions.shape[1]


def bootstrap_obs_index(replay: EpisodeReplay) -> jnp.ndarray:
    """``(E * T,)`` rows of :func:`flat_obs` holding each transition's bootstrap state."""
    capacity, steps = replay.actions.shape
    start = (jnp.arange(capacity, dtype=jnp.int32) * (steps + 1))[:, None]
    return (start + replay.bootstrap_index).reshape(-1)


def per_episode(fn, replay: EpisodeReplay):
    """``fn(obs, bootstrap_index, partial_return, bootstrap_weight)`` over the episode slots, one
    at a time (``lax.map``: the intermediates stay one episode large); returns the stacked results."""
    return jax.lax.map(
        lambda xs: fn(*xs),
        (replay.obs, replay.bootstrap_index, replay.partial_return, replay.bootstrap_weight),
    )
