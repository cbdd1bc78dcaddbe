"""Discrete force levels as an action adapter over the continuous structural env.

An action is an int32 index into ``params.force_levels`` [N]: it commands that force on the
plant's one device, and everything else (the delay line, the plant, the reward, the observation)
is the continuous env's own :meth:`~jaxrl_delay.envs.structural.Env.step_command`. The adapter
is the discrete face of the learner contract (:class:`jaxrl_delay.envs.contract.DiscreteEnvironment`),
and its observation's commands in flight are a window a learner can rebuild from its stored
actions (:class:`~jaxrl_delay.envs.contract.HasCommandWindow`).
"""

from __future__ import annotations

import dataclasses

from .structural import Env, EnvParams


@dataclasses.dataclass(frozen=True)
class DiscreteForces:
    """The continuous env ``env`` (one device) driven by ``n_actions`` force levels; every other
    attribute is the env's (hashable, safe as a jit static)."""

    env: Env
    n_actions: int

    def __post_init__(self):
        if self.env.n_devices != 1 or self.env.residual:
            raise ValueError(f"env: force levels drive one device without a base law; got {self.env.n_devices} "
                             f"devices, residual={self.env.residual}")

    continuous = False
    action_dim = 0  # discrete (:func:`jaxrl_delay.envs.contract.action_dim_of`)

    def __getattr__(self, name):
        if name == "env" or name.startswith("__"):  # copy and pickle probe these before the fields exist
            raise AttributeError(name)
        return getattr(self.env, name)

    @property
    def command_window(self) -> tuple[int, int] | None:
        """``(offset, width)`` of the commands in flight in the observation (``observe_pending``),
        else None: the optional hook of :class:`jaxrl_delay.envs.contract.HasCommandWindow`."""
        return (self.env.n_sensors, self.env.d_max_steps) if self.env.observe_pending else None

    def command_values(self, params: EnvParams):
        """``(delay, values)``: the window's entry j is ``values[a_(t - delay + j)]`` (see
        :class:`jaxrl_delay.learn.replay.CommandWindow`), the commanded force over its scale."""
        return params.delay, params.force_levels / params.command_scale

    def commanded_force(self, action, params: EnvParams):
        """The force [N] action ``action`` commands: ``force_levels[action]``."""
        return params.force_levels[action]

    def step(self, key, state, action, params: EnvParams):
        """Advance one control step. Returns (obs, state, reward, terminated, truncated, info)."""
        return self.env.step_command(key, state, self.commanded_force(action, params), params)
