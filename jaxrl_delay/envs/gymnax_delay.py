"""Delays for any gymnax environment: ``DelayedAction`` and ``DelayedObservation``.

Both wrap a gymnax (>= 1.0) ``Environment`` and are gymnax environments themselves: ``reset``,
``step`` (with gymnax's auto-reset and ``info["truncated"]``), ``default_params``,
``action_space`` and ``observation_space`` work as on the inner env. Their params hold the
inner env's params and ``delay`` in steps as a traced field, so ``params.replace(delay=d)``
vmaps delays inside one compiled program (``0 <= delay <= d_max``, ``d_max`` static).

* ``DelayedAction(env, d_max, noop_action)``: the action applied at step t is the one chosen at
  step t - delay; for the first ``delay`` steps of an episode ``noop_action`` acts (a required
  argument: most envs have no natural noop; ``noop_cycle=True`` takes a leading axis of noops that act
  in turn, e.g. CartPole's left and right pushes). Action pytrees work, and so do float actions of
  a Box space (the noop is then typically ``jnp.zeros(shape)``). ``augment=True`` appends the
  actions in flight, soonest first (zero beyond the delay), flattened, to the observation: the
  standard delay-aware baseline. A Discrete space's actions appear one-hot; a Box space's each
  divided elementwise by the box's ``high`` (so in [-1, 1] for a symmetric box).
* ``DelayedObservation(env, d_max)``: the observation returned at step t is the inner env's from
  step t - delay; for the first ``delay`` steps, the episode's first observation. Rewards and
  terminations are not delayed. (For control, a constant action delay and a constant observation
  delay of the same length are equivalent; users ask for either.)

Neither wrapper draws random numbers: the inner env gets exactly the keys it would get unwrapped
(gymnax's ``step`` splits its key into the step's and the auto-reset's, and both wrappers pass
them through), and an auto-reset starts an empty delay line.

Both keep their line in :mod:`jaxrl_delay.envs.delay`, the ring buffer the structural env uses
too, so one implementation decides what "delayed by d steps" means everywhere.

Hand-written rather than taken from ``delayed_env_wrapper``: that wrapper sizes its buffer by the
delay itself (a static shape, so delays cannot vmap), hard-codes CartPole's observation bounds,
and returns all-ones observations while its buffer fills.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct
from gymnax.environments import environment, spaces

from . import delay as delay_line


@struct.dataclass
class DelayedParams:
    inner: Any  # the wrapped env's params
    delay: jnp.ndarray  # int32 steps, 0 <= delay <= d_max (traced: vmap it)


@struct.dataclass
class DelayedState:
    inner: Any  # the wrapped env's state
    line: delay_line.DelayLine  # the last d_max + 1 actions or observations (any pytree)
    time: jnp.ndarray  # int32 steps in this episode


class _Delayed(environment.Environment):
    def __init__(self, env: environment.Environment, d_max: int):
        if int(d_max) != d_max or d_max < 0:
            raise ValueError(f"d_max: must be a whole number of steps >= 0, got {d_max!r}")
        self.env, self.d_max = env, int(d_max)

    @property
    def default_params(self) -> DelayedParams:
        return DelayedParams(inner=self.env.default_params, delay=jnp.zeros((), jnp.int32))

    def params(self, delay: int, inner=None) -> DelayedParams:
        """Params with ``delay`` steps (checked against ``d_max``) and the inner params (default: its defaults)."""
        if int(delay) != delay or not 0 <= delay <= self.d_max:
            raise ValueError(f"delay: must be a whole number of steps in [0, d_max={self.d_max}], got {delay!r}")
        return DelayedParams(inner=self.env.default_params if inner is None else inner,
                             delay=jnp.asarray(delay, jnp.int32))

    def is_truncated(self, state: DelayedState, params: DelayedParams):
        return self.env.is_truncated(state.inner, params.inner)

    def is_terminated(self, state: DelayedState, params: DelayedParams):
        return self.env.is_terminated(state.inner, params.inner)

    def action_space(self, params: DelayedParams | None = None):
        return self.env.action_space(None if params is None else params.inner)

    @property
    def num_actions(self) -> int:
        return self.env.num_actions

    @property
    def name(self) -> str:
        return f"{type(self).__name__}({self.env.name}, d_max={self.d_max})"


class DelayedAction(_Delayed):
    """The action chosen at step t acts at step t + delay (see the module docstring)."""

    def __init__(self, env: environment.Environment, d_max: int, noop_action, augment: bool = False,
                 noop_cycle: bool = False):
        super().__init__(env, d_max)
        self.noop_action, self.noop_cycle = noop_action, bool(noop_cycle)
        self.augment = bool(augment)
        space = env.action_space(env.default_params)
        if self.augment and isinstance(space, spaces.Box):
            _check_scalable(env.name, space)
        elif self.augment and not isinstance(space, spaces.Discrete):
            raise ValueError(f"augment: the actions in flight need a Discrete (one-hot) or Box (scaled) action "
                             f"space, {env.name} has {space!r}")
        if self.noop_cycle and not all(jnp.ndim(x) >= 1 and jnp.shape(x)[0] >= 1
                                       for x in jax.tree.leaves(noop_action)):
            raise ValueError("noop_action: with noop_cycle=True it needs a leading axis of one or more actions")
        if isinstance(space, spaces.Box):
            # The line holds arrays of the noop's shape: a noop of another shape would broadcast silently.
            want = tuple(jnp.shape(jnp.zeros(space.shape)))
            got = tuple(jnp.shape(noop_action))[1:] if self.noop_cycle else tuple(jnp.shape(noop_action))
            if got != want:
                raise ValueError(f"noop_action: {env.name}'s Box action space {space!r} needs a noop of shape {want}"
                                 f"{' after the leading axis of noops' if self.noop_cycle else ''}, got shape {got}")

    def noop_at(self, time):
        """The action that acts at step ``time`` of an episode while the line fills: the noop, or
        with ``noop_cycle`` the noops in turn (e.g. CartPole's left and right pushes, which has no noop)."""
        if not self.noop_cycle:
            return self.noop_action
        return jax.tree.map(lambda x: x[time % x.shape[0]], self.noop_action)

    def reset_env(self, key, params: DelayedParams):
        obs, inner = self.env.reset_env(key, params.inner)
        state = DelayedState(inner=inner, line=delay_line.full(self.d_max, self.noop_at(0)),
                             time=jnp.zeros((), jnp.int32))
        return self._observe(obs, state, params), state

    def step_env(self, key, state: DelayedState, action, params: DelayedParams):
        line = delay_line.push(state.line, action)
        # Before `delay` actions were chosen this episode, the line still holds the noop there.
        applied = delay_line.read(line, params.delay)
        if self.noop_cycle:
            filling = state.time < params.delay
            applied = jax.tree.map(lambda a, n: jnp.where(filling, n, a), applied, self.noop_at(state.time))
        obs, inner, reward, terminated, info = self.env.step_env(key, state.inner, applied, params.inner)
        state = DelayedState(inner=inner, line=line, time=state.time + 1)
        return self._observe(obs, state, params), state, reward, terminated, {**info, "applied_action": applied}

    def pending(self, state: DelayedState, params: DelayedParams):
        """``(actions, in_flight)``: the actions in flight, soonest first, entry j acting j + 1
        steps from now where ``in_flight[j]`` (j < delay); entries j >= delay are padding, the
        noop (with ``noop_cycle``, the noop whose turn that step would be)."""
        if not self.noop_cycle:
            return delay_line.pending(state.line, params.delay, fill=self.noop_action), \
                delay_line.in_flight(state.line, params.delay)
        j = jnp.arange(self.d_max)
        noops = jax.vmap(self.noop_at)(state.time + j)
        values = delay_line.pending(state.line, params.delay, fill=noops)
        # The line holds noop_at(0) where nothing was chosen yet; the fill's later noops act in turn.
        filling = state.time + j < params.delay
        values = jax.tree.map(lambda v, n: jnp.where(filling.reshape((-1,) + (1,) * (v.ndim - 1)), n, v),
                              values, noops)
        return values, delay_line.in_flight(state.line, params.delay)

    def _observe(self, obs, state: DelayedState, params: DelayedParams):
        if not self.augment:
            return obs
        values, in_flight = self.pending(state, params)
        space = self.action_space(params)
        if isinstance(space, spaces.Box):
            # (d_max, *shape) / high: the pending actions on the scale of the box, whatever its units.
            block = values / jnp.broadcast_to(jnp.asarray(space.high, jnp.float32), space.shape)
            block = block * in_flight.reshape((-1,) + (1,) * (block.ndim - 1))
        else:
            block = jax.nn.one_hot(values, self.env.num_actions) * in_flight[:, None]
        return jnp.concatenate([jnp.ravel(obs), block.reshape(-1).astype(jnp.result_type(obs, jnp.float32))])

    def observation_space(self, params: DelayedParams | None = None):
        inner = self.env.observation_space(self.env.default_params if params is None else params.inner)
        if not self.augment:
            return inner
        block_low, block_high = self._pending_bounds(params)
        low = jnp.concatenate([jnp.ravel(jnp.broadcast_to(inner.low, inner.shape)), block_low])
        high = jnp.concatenate([jnp.ravel(jnp.broadcast_to(inner.high, inner.shape)), block_high])
        return spaces.Box(low, high, (_size(inner) + block_low.shape[0],), jnp.float32)

    def _pending_bounds(self, params: DelayedParams | None):
        """Flat bounds of the augmented block: one-hot entries lie in [0, 1]; a Box's entries are
        ``a / high`` for ``a`` in [low, high], or 0 beyond the delay."""
        space = self.action_space(params)
        if not isinstance(space, spaces.Box):
            n = self.d_max * self.env.num_actions
            return jnp.zeros(n), jnp.ones(n)
        high = jnp.broadcast_to(jnp.asarray(space.high, jnp.float32), space.shape)
        ends = jnp.stack([jnp.broadcast_to(jnp.asarray(space.low, jnp.float32), space.shape) / high,
                          jnp.ones(space.shape), jnp.zeros(space.shape)])
        low, high = jnp.ravel(ends.min(0)), jnp.ravel(ends.max(0))
        return jnp.tile(low, self.d_max), jnp.tile(high, self.d_max)


class DelayedObservation(_Delayed):
    """The observation returned at step t is the inner env's from step t - delay."""

    def reset_env(self, key, params: DelayedParams):
        obs, inner = self.env.reset_env(key, params.inner)
        state = DelayedState(inner=inner, line=delay_line.full(self.d_max, obs), time=jnp.zeros((), jnp.int32))
        return obs, state

    def step_env(self, key, state: DelayedState, action, params: DelayedParams):
        obs, inner, reward, terminated, info = self.env.step_env(key, state.inner, action, params.inner)
        line = delay_line.push(state.line, obs)
        state = DelayedState(inner=inner, line=line, time=state.time + 1)
        return delay_line.read(line, params.delay), state, reward, terminated, {**info, "current_observation": obs}

    def observation_space(self, params: DelayedParams | None = None):
        return self.env.observation_space(self.env.default_params if params is None else params.inner)


def _size(space) -> int:
    return int(jnp.prod(jnp.asarray(space.shape)))


def _check_scalable(name: str, space: spaces.Box) -> None:
    """The augmented block divides a Box's actions by its ``high``: it must be finite and non-zero."""
    high = jnp.asarray(space.high, jnp.float32)
    if not bool(jnp.all(jnp.isfinite(high) & (high != 0))):
        raise ValueError(f"augment: the actions in flight are divided by the action space's high, which must be "
                         f"finite and non-zero; {name} has {space!r}")
