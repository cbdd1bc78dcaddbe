"""Device-resident replay of whole episodes or segments, serving multi-step and filtered targets.

The buffer keeps slots of T steps in a ring of ``capacity_episodes`` slots. A slot is either

* one *episode* of at most T steps (a time limit; the structural env): its rows are the
  observations ``s_0..s_T`` (T + 1 rows), and a step's bootstrap state is one of them; or
* one *segment* of exactly T env steps, in which episodes end and restart (auto-reset): its rows
  are the T observations acted on, then the T next observations as the env returned them, before
  any reset (2T rows), so a bootstrap state at an episode's end is its true last observation.

Either way the first T rows are the states acted on. When a slot is added, its targets' reward
part is computed once for all its steps (:func:`targets.episode_targets`,
:func:`targets.segment_targets`), so a sampled transition carries its partial return, the row of
its bootstrap observation and the bootstrap weight: sampling costs O(batch), whatever the
filter's length.

Written here rather than taken from flashbax: flashbax's trajectory buffer serves windows of
consecutive steps, which for a filter thousands of steps long means gathering thousands of
rewards per sample and per update. Precomputing the windowed sums per episode (one FFT) is
what makes long filters cheap, and it needs the episode-shaped layout below.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class EpisodeReplay:
    obs: jnp.ndarray  # (E, R, obs_dim): R = T + 1 (an episode's s_0..s_T) or 2T (a segment; see above)
    actions: jnp.ndarray  # (E, T) int32 (discrete) or (E, T, action_dim) float32 (continuous, in [-1, 1])
    partial_return: jnp.ndarray  # (E, T) weighted reward sum of each step's target
    bootstrap_index: jnp.ndarray  # (E, T) int32 row of obs[e] holding the bootstrap state
    bootstrap_weight: jnp.ndarray  # (E, T)
    length: jnp.ndarray  # (E,) int32 steps each episode lasted (T unless it ended early); 0: empty slot
    count: jnp.ndarray  # int32 episodes added so far


def capacity_in_episodes(capacity_transitions: int, episode_steps: int) -> int:
    """Whole episodes that fit in ``capacity_transitions`` (at least one)."""
    return max(1, int(capacity_transitions) // int(episode_steps))


def slot_rows(steps: int, segments: bool = False) -> int:
    """Observation rows per slot of ``steps`` steps: T + 1 for an episode, 2T for a segment."""
    return 2 * steps if segments else steps + 1


def init(capacity_episodes: int, episode_steps: int, obs_size: int, dtype=jnp.float32,
         segments: bool = False, action_shape: tuple = (), action_dtype=jnp.int32) -> EpisodeReplay:
    """An empty ring of episode slots (T + 1 rows each) or, with ``segments``, segment slots (2T);
    one action is ``action_shape`` of ``action_dtype`` (a discrete index by default)."""
    e, t = capacity_episodes, episode_steps
    return EpisodeReplay(
        obs=jnp.zeros((e, slot_rows(t, segments), obs_size), dtype),
        actions=jnp.zeros((e, t) + tuple(action_shape), action_dtype),
        partial_return=jnp.zeros((e, t), dtype),
        bootstrap_index=jnp.zeros((e, t), jnp.int32),
        bootstrap_weight=jnp.zeros((e, t), dtype),
        length=jnp.zeros((e,), jnp.int32),
        count=jnp.zeros((), jnp.int32),
    )


def add_episode(replay: EpisodeReplay, obs, actions, partial_return, bootstrap_index, bootstrap_weight, length=None):
    """Write one episode into the oldest slot; ``length`` (default T): the steps it lasted, the
    rest of its T rows are never sampled."""
    length = replay.actions.shape[1] if length is None else length
    slot = replay.count % replay.actions.shape[0]
    put = lambda buf, value: jax.lax.dynamic_update_index_in_dim(buf, value.astype(buf.dtype), slot, 0)  # noqa: E731
    return EpisodeReplay(
        obs=put(replay.obs, obs),
        actions=put(replay.actions, actions),
        partial_return=put(replay.partial_return, partial_return),
        bootstrap_index=put(replay.bootstrap_index, bootstrap_index),
        bootstrap_weight=put(replay.bootstrap_weight, bootstrap_weight),
        length=replay.length.at[slot].set(jnp.asarray(length, jnp.int32)),
        count=replay.count + 1,
    )


# --------------------------------------------------------------------------
# Sampling (see jaxrl_delay.learn.dqn_update): a whole episode's samples are drawn at once, as flat
# transition indices ``e * T + t``, and served from tables built once per episode.
# --------------------------------------------------------------------------


def draw_transitions(replay: EpisodeReplay, key, shape) -> jnp.ndarray:
    """Flat indices ``e * T + t`` (int32, of the given shape), uniform over the stored transitions.

    One integer ``i`` is drawn uniformly below the number of stored transitions and mapped to the
    ``i``-th transition in slot order: when every episode is T steps long this is ``e * T + t = i``
    itself, so full-length episodes draw exactly what a plain uniform index over ``E * T`` draws.
    """
    steps = replay.actions.shape[1]
    ends = jnp.cumsum(replay.length)
    i = jax.random.randint(key, shape, 0, jnp.maximum(ends[-1], 1))
    slot = jnp.searchsorted(ends, i, side="right").astype(jnp.int32)
    start = (ends - replay.length)[slot]
    return slot * steps + (i - start)


def flat_obs(replay: EpisodeReplay) -> jnp.ndarray:
    """The observations as one ``(E * R, obs_dim)`` table."""
    return replay.obs.reshape((-1,) + replay.obs.shape[2:])


def acting_obs(replay: EpisodeReplay) -> jnp.ndarray:
    """``(E, T, obs_dim)``: the states acted on (the first T rows of every slot)."""
    return replay.obs[:, :replay.actions.shape[1]]


def obs_index(replay: EpisodeReplay, index):
    """Row of :func:`flat_obs` holding s_t for the flat transition index ``e * T + t``."""
    steps, rows = replay.actions.shape[1], replay.obs.shape[1]
    return index + (index // steps) * (rows - steps)


def bootstrap_obs_index(replay: EpisodeReplay) -> jnp.ndarray:
    """``(E * T,)`` rows of :func:`flat_obs` holding each transition's bootstrap state."""
    capacity, rows = replay.obs.shape[:2]
    start = (jnp.arange(capacity, dtype=jnp.int32) * rows)[:, None]
    return (start + replay.bootstrap_index).reshape(-1)


def bootstrap_rows(replay: EpisodeReplay, index) -> jnp.ndarray:
    """Rows of :func:`flat_obs` holding the bootstrap states of the flat transitions ``index``
    (what ``bootstrap_obs_index(replay)[index]`` gives, without building the whole table)."""
    steps, rows = replay.actions.shape[1], replay.obs.shape[1]
    return (index // steps) * rows + replay.bootstrap_index.reshape(-1)[index]


def per_episode(fn, replay: EpisodeReplay, expand=None):
    """``fn(obs, bootstrap_index, partial_return, bootstrap_weight)`` over the episode slots, one
    at a time (``lax.map``: the intermediates stay one episode large); returns the stacked results.
    ``expand(stored_obs, actions)``, if given, rebuilds one episode's observations from what the
    replay stores (see :class:`CommandWindow`)."""

    def one(xs):
        obs, actions, *rest = xs
        return fn(obs if expand is None else expand(obs, actions), *rest)

    return jax.lax.map(
        one, (replay.obs, replay.actions, replay.bootstrap_index, replay.partial_return, replay.bootstrap_weight))


# --------------------------------------------------------------------------
# Observations that hold the commands in flight: stored without them, rebuilt from the actions.
# --------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class CommandWindow:
    """Columns ``offset .. offset + width`` of the env's observation hold the commands in flight:
    entry j of s_t is ``values[a_(t - delay + j)]`` for ``j < delay`` and ``t - delay + j >= 0``,
    else 0 (the delay line starts empty). Those columns are a function of the episode's actions,
    which the replay keeps anyway, so it stores the other columns only (1000 commands in flight
    would make a 10-episode replay 240 MB per run instead of about 1.5 MB) and rebuilds the block
    when an observation is read. ``delay`` and ``values`` are the run's (traced); see
    :meth:`jaxrl_delay.envs.structural.Env.command_window`.
    """

    offset: int
    width: int

    def strip(self, obs):
        """The stored columns of ``obs`` (..., full size)."""
        return jnp.concatenate([obs[..., :self.offset], obs[..., self.offset + self.width:]], axis=-1)

    def rebuild(self, stored, t, actions_of, steps: int, delay, values):
        """Full observations from ``stored`` rows (..., stored size) of steps ``t`` (...);
        ``actions_of(step indices)`` gives the actions of each row's episode (``steps`` long) there."""
        j = jnp.arange(self.width)
        src = t[..., None] - delay + j
        valid = (j < delay) & (src >= 0)
        window = jnp.where(valid, values[actions_of(jnp.clip(src, 0, steps - 1))], 0.0).astype(stored.dtype)
        return jnp.concatenate([stored[..., :self.offset], window, stored[..., self.offset:]], axis=-1)

    def complete(self, stored, rows, replay: EpisodeReplay, delay, values):
        """Full observations from the ``stored`` columns of rows ``rows`` of :func:`flat_obs`
        (``e * (T + 1) + t``)."""
        steps = replay.actions.shape[1]
        episode, t = rows // (steps + 1), rows % (steps + 1)
        flat_actions = replay.actions.reshape(-1)
        return self.rebuild(stored, t, lambda s: flat_actions[episode[..., None] * steps + s], steps, delay, values)

    def episode(self, stored, actions, delay, values):
        """One episode's full observations (T + 1, full size) from its stored rows and actions (T,)."""
        return self.rebuild(stored, jnp.arange(stored.shape[0]), lambda s: actions[s], actions.shape[0], delay,
                            values)
