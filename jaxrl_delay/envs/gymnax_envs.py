"""gymnax in both directions: the structural env as a gymnax ``Environment``, and any gymnax env
with a Discrete or Box action space as an env the trainer runs
(:class:`jaxrl_delay.envs.contract.Environment`).

* ``env, params = jd.make("StructuralControl-v0", **overrides)`` mirrors ``gymnax.make``:
  ``StructuralControl`` has ``default_params``, ``action_space`` (``Discrete(n_actions)``, or
  with ``action="continuous"`` ``Box(-1, 1, (action_dim,), float32)``: the env scales by
  ``force_max`` itself), ``observation_space``, and ``step(key, state, action, params) -> (obs, state, reward,
  terminated, truncated, info)`` with gymnax's auto-reset (``info["truncated"]``,
  ``info["final_observation"]``). ``overrides`` are :class:`EnvConfig` fields, plus ``structure``
  (a preset name or a :class:`~jaxrl_delay.physics.plant.Plant`), ``motion`` (a :class:`GroundMotion`, default: the
  embedded synthetic one) and ``delay_s``.
* ``GymnaxTask(env, params)`` runs a gymnax env (e.g. ``DelayedAction(gymnax.make(
  "CartPole-v1")[0], ...)``) in the trainer. A Discrete action space gives a discrete task
  (``n_actions``, int32 actions); a Box space with finite bounds a continuous one: ``action_dim``
  is the box's size and an action in [-1, 1]^action_dim is clipped and mapped linearly onto
  [low, high] (reshaped to the box's shape, in its dtype) before the env sees it. Other spaces
  are refused. It steps with ``step_env``, which does not reset
  itself, so the trainer sees the true last observation of an episode and ends it there: a
  termination (no bootstrap) or the env's time limit ``max_steps_in_episode`` (truncation:
  bootstrap), exactly as for the structural env. Observations are flattened to float32.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from gymnax.environments import environment, spaces

from ..physics.ground_motion import GroundMotion, default_motion
from ..physics.plant import Plant
from ..physics.presets import preset
from .structural import Env, EnvConfig, EnvParams, make_env, make_params

ENV_IDS = ("StructuralControl-v0",)


class StructuralControl(environment.Environment):
    """The structural env (:class:`jaxrl_delay.envs.structural.Env`) behind gymnax's API."""

    def __init__(self, env: Env, default: EnvParams):
        self.env, self._default = env, default

    @property
    def default_params(self) -> EnvParams:
        return self._default

    def reset_env(self, key, params: EnvParams):
        return self.env.reset(key, params)

    def step_env(self, key, state, action, params: EnvParams):
        obs, state, reward, terminated, _, info = self.env.step(key, state, action, params)
        return obs, state, reward, terminated, info

    def is_truncated(self, state, params: EnvParams):
        return state.t >= self.env.episode_steps

    def is_terminated(self, state, params: EnvParams):
        return jnp.zeros((), bool)

    @property
    def num_actions(self) -> int:
        """Discrete actions, or (gymnax's convention for a Box, e.g. Pendulum's 1) the action's size."""
        return self.env.action_dim if self.env.continuous else self.env.n_actions

    def action_space(self, params: EnvParams | None = None):
        if self.env.continuous:
            return spaces.Box(-1.0, 1.0, (self.env.action_dim,), jnp.float32)
        return spaces.Discrete(self.env.n_actions)

    def observation_space(self, params: EnvParams | None = None):
        """Normalised responses (unbounded: a controller can make them grow)."""
        n = self.env.observation_size
        return spaces.Box(-jnp.inf, jnp.inf, (n,), jnp.float32)

    @property
    def name(self) -> str:
        return "StructuralControl-v0"


def make(env_id: str, *, structure: str | Plant = "paper_matched", motion: GroundMotion | None = None,
         delay_s: float = 0.0, **config):
    """``(env, params)`` like ``gymnax.make``; see the module docstring."""
    if env_id not in ENV_IDS:
        raise ValueError(f"env_id: unknown environment {env_id!r}; this project registers {list(ENV_IDS)}")
    fields = {f.name for f in dataclasses.fields(EnvConfig)}
    unknown = sorted(set(config) - fields)
    if unknown:
        raise ValueError(f"make: unknown EnvConfig fields {unknown}; choose from {sorted(fields)}")
    structure = preset(structure) if isinstance(structure, str) else structure
    env_config = EnvConfig(**config)
    params = make_params(structure, default_motion() if motion is None else motion, env_config, delay_s=delay_s)
    wrapper = StructuralControl(make_env(structure, env_config), params)
    return wrapper, wrapper.default_params


@dataclasses.dataclass(frozen=True, eq=False)
class GymnaxTask:
    """A gymnax env with a Discrete or Box action space under the trainer's contract (see the
    module docstring).

    ``params`` fixes the static facts (episode length, observation size, action space); the
    trainer's run params may be any params of the same shapes (e.g. other delays).
    """

    env: Any
    params: Any

    def __post_init__(self):
        space = self.env.action_space(self.params)
        if isinstance(space, spaces.Box):
            _check_box(self.env.name, space)
        elif not isinstance(space, spaces.Discrete):
            raise ValueError(f"env: the trainer needs a Discrete or Box action space, {self.env.name} has {space!r}")

    def __hash__(self):
        return id(self)

    @property
    def _box(self) -> spaces.Box | None:
        space = self.env.action_space(self.params)
        return space if isinstance(space, spaces.Box) else None

    @property
    def episode_steps(self) -> int:
        return int(_inner_params(self.params).max_steps_in_episode)

    @property
    def action_dim(self) -> int:
        """The size of a Box action space (a continuous task), or 0 (a discrete task)."""
        box = self._box
        return 0 if box is None else math.prod(_shape(box))

    @property
    def n_actions(self) -> int:
        """The Discrete space's size; a Box task has none (AttributeError, so ``hasattr`` is False)."""
        box = self._box
        if box is not None:
            raise AttributeError(f"n_actions: {self.env.name} has a Box action space {box!r}; "
                                 f"use action_dim ({self.action_dim}) and actions in [-1, 1]")
        return int(self.env.action_space(self.params).n)

    @property
    def observation_size(self) -> int:
        obs, _ = jax.eval_shape(self.env.reset_env, jax.random.PRNGKey(0), self.params)
        return int(sum(x.size for x in jax.tree.leaves(obs)))

    @property
    def delay_free_size(self) -> int:
        """The observation's leading entries that hold the inner env's own observation, without the
        actions in flight a ``DelayedAction(augment=True)`` appends (:class:`HasDelayFreeState`)."""
        inner = getattr(self.env, "env", None)
        if inner is None or not getattr(self.env, "augment", False):
            return self.observation_size
        obs, _ = jax.eval_shape(inner.reset_env, jax.random.PRNGKey(0), _first_inner(self.params))
        return int(sum(x.size for x in jax.tree.leaves(obs)))

    def delay_of(self, params):
        """The run's delay [env steps] (traced; 0 for an env without a delay wrapper)."""
        return getattr(params, "delay", jnp.zeros((), jnp.int32))

    def reset(self, key, params):
        obs, state = self.env.reset_env(key, params)
        return _flat(obs), state

    def step(self, key, state, action, params):
        if self._box is not None:
            action = to_box(self.env.action_space(params), action)
        obs, state, reward, terminated, info = self.env.step_env(key, state, action, params)
        truncated = self.env.is_truncated(state, params) & ~terminated
        return _flat(obs), state, jnp.asarray(reward, jnp.float32), terminated, truncated, info


def to_box(space: spaces.Box, action):
    """Map an action in [-1, 1]^size (clipped first) linearly onto ``[low, high]`` of ``space``,
    reshaped to its shape and cast to its dtype. Written as ``mid + a * half`` so that a symmetric
    box maps exactly to ``a * high``."""
    shape = _shape(space)
    size = math.prod(shape)
    action = jnp.asarray(action)
    if action.size != size:
        raise ValueError(f"action: the task takes a float array of shape ({size},) in [-1, 1], "
                         f"got shape {action.shape}")
    a = jnp.clip(action.astype(jnp.float32).reshape(shape), -1.0, 1.0)
    low = jnp.broadcast_to(jnp.asarray(space.low, jnp.float32), shape)
    high = jnp.broadcast_to(jnp.asarray(space.high, jnp.float32), shape)
    mid, half = (high + low) / 2, (high - low) / 2
    return (mid + a * half).astype(space.dtype)


def _check_box(name: str, space: spaces.Box) -> None:
    """A Box is mappable from [-1, 1] only with finite bounds, low <= high."""
    shape = _shape(space)
    low = np.broadcast_to(np.asarray(space.low, np.float64), shape)
    high = np.broadcast_to(np.asarray(space.high, np.float64), shape)
    if math.prod(shape) < 1:
        raise ValueError(f"env: {name} has an empty Box action space {space!r}")
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low <= high)):
        raise ValueError(f"env: a Box action space needs finite bounds low <= high to map [-1, 1] onto, "
                         f"{name} has {space!r}")


def _shape(space: spaces.Box) -> tuple[int, ...]:
    """The box's shape as a tuple (gymnax allows a bare int)."""
    return (int(space.shape),) if isinstance(space.shape, int) else tuple(int(n) for n in space.shape)


def _flat(obs):
    return jnp.concatenate([jnp.ravel(x).astype(jnp.float32) for x in jax.tree.leaves(obs)])


def _inner_params(params):
    while hasattr(params, "inner"):
        params = params.inner
    return params


def _first_inner(params):
    """The params one wrapper down (a delay wrapper's ``inner``)."""
    return getattr(params, "inner", params)
