"""gymnax in both directions: the structural env as a gymnax ``Environment``, and any discrete
gymnax env as an env the trainer runs (:class:`jaxrl_delay.envs.contract.Environment`).

* ``env, params = jd.make("StructuralControl-v0", **overrides)`` mirrors ``gymnax.make``:
  ``StructuralControl`` has ``default_params``, ``action_space`` (``Discrete(n_actions)``),
  ``observation_space``, and ``step(key, state, action, params) -> (obs, state, reward,
  terminated, truncated, info)`` with gymnax's auto-reset (``info["truncated"]``,
  ``info["final_observation"]``). ``overrides`` are :class:`EnvConfig` fields, plus ``structure``
  (a preset name or a :class:`Structure`), ``motion`` (a :class:`GroundMotion`, default: the
  embedded synthetic one) and ``delay_s``.
* ``GymnaxTask(env, params)`` runs a discrete-action gymnax env (e.g. ``DelayedAction(gymnax.make(
  "CartPole-v1")[0], ...)``) in the trainer. It steps with ``step_env``, which does not reset
  itself, so the trainer sees the true last observation of an episode and ends it there: a
  termination (no bootstrap) or the env's time limit ``max_steps_in_episode`` (truncation:
  bootstrap), exactly as for the structural env. Observations are flattened to float32.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
from gymnax.environments import environment, spaces

from ..physics.ground_motion import GroundMotion, default_motion
from ..physics.structure import Structure, preset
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
        return self.env.n_actions

    def action_space(self, params: EnvParams | None = None):
        return spaces.Discrete(self.env.n_actions)

    def observation_space(self, params: EnvParams | None = None):
        """Normalised responses (unbounded: a controller can make them grow)."""
        n = self.env.observation_size
        return spaces.Box(-jnp.inf, jnp.inf, (n,), jnp.float32)

    @property
    def name(self) -> str:
        return "StructuralControl-v0"


def make(env_id: str, *, structure: str | Structure = "paper_matched", motion: GroundMotion | None = None,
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
    """A discrete-action gymnax env under the trainer's contract (see the module docstring).

    ``params`` fixes the static facts (episode length, observation size); the trainer's run
    params may be any params of the same shapes (e.g. other delays).
    """

    env: Any
    params: Any

    def __post_init__(self):
        space = self.env.action_space(self.params)
        if not isinstance(space, spaces.Discrete):
            raise ValueError(f"env: the trainer needs a Discrete action space, {self.env.name} has {space!r}")

    def __hash__(self):
        return id(self)

    @property
    def episode_steps(self) -> int:
        return int(_inner_params(self.params).max_steps_in_episode)

    @property
    def n_actions(self) -> int:
        return int(self.env.action_space(self.params).n)

    @property
    def observation_size(self) -> int:
        obs, _ = jax.eval_shape(self.env.reset_env, jax.random.PRNGKey(0), self.params)
        return int(sum(x.size for x in jax.tree.leaves(obs)))

    def reset(self, key, params):
        obs, state = self.env.reset_env(key, params)
        return _flat(obs), state

    def step(self, key, state, action, params):
        obs, state, reward, terminated, info = self.env.step_env(key, state, action, params)
        truncated = self.env.is_truncated(state, params) & ~terminated
        return _flat(obs), state, jnp.asarray(reward, jnp.float32), terminated, truncated, info


def _flat(obs):
    return jnp.concatenate([jnp.ravel(x).astype(jnp.float32) for x in jax.tree.leaves(obs)])


def _inner_params(params):
    while hasattr(params, "inner"):
        params = params.inner
    return params
