"""The env-learner contract: what a learner may assume of an environment, as typed Protocols.

An environment is a static, hashable object (a jit static: shapes and loop structure only) and
pure functions over two pytrees, its params (everything physical, vmappable) and its state::

    obs, state = env.reset(key, params)
    obs, state, reward, terminated, truncated, info = env.step(key, state, action, params)

* ``key`` is a fresh PRNG key for every reset and every step (the trainer derives them with
  ``fold_in`` from the run's seed, the episode and the step), so a random environment draws its
  randomness from the key and its runs reproduce from their seeds. A deterministic env ignores it.
* ``terminated``: the episode reached a terminal state, whose value is zero: targets stop there
  and do not bootstrap. ``truncated``: the episode was cut by a time limit: targets bootstrap from
  the last observation. An episode ends at the first step that reports either; the env does not
  reset itself (the learner calls ``reset``), and steps the learner takes after the end are
  ignored. The learner also ends an episode at ``episode_steps`` (a time limit: it bootstraps).
* ``info`` is a dict of arrays, free for the env's own diagnostics.

Domain metrics are optional (:class:`HasStepMetrics`): an env that has ``step_metrics`` tells
the trainer which per-step magnitudes to log as episode peaks (``peak_<name>``); an env without
it trains the same and logs the return and the losses only.

Observations that hold the env's own recent actions are optional too (:class:`HasCommandWindow`):
the learner then stores observations without that block and rebuilds it from its stored actions.

The contract is structural (``typing.Protocol``): an env does not inherit from anything, and
``isinstance(env, Environment)`` checks that it has the attributes.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

StepResult = tuple  # (obs, state, reward, terminated, truncated, info)


@runtime_checkable
class Environment(Protocol):
    """A discrete-action environment the trainer can run (see the module docstring)."""

    @property
    def episode_steps(self) -> int:
        """The longest episode the learner plays (static); it ends there by truncation."""

    @property
    def n_actions(self) -> int:
        """Actions are the integers ``0 .. n_actions - 1``."""

    @property
    def observation_size(self) -> int:
        """Observations are float vectors of this length."""

    def reset(self, key, params) -> tuple[Any, Any]:
        """``(obs, state)`` at the start of an episode."""

    def step(self, key, state, action, params) -> StepResult:
        """``(obs, state, reward, terminated, truncated, info)`` after one action."""


@runtime_checkable
class HasStepMetrics(Protocol):
    """An env whose per-step magnitudes the trainer logs as episode peaks."""

    def step_metrics(self, info: dict, params) -> dict:
        """Scalars of this step (from ``info``); the trainer logs each one's episode maximum."""


@runtime_checkable
class HasCommandWindow(Protocol):
    """An env whose observation holds its own recent actions (the commands in flight), so the
    learner may store observations without them and rebuild them from the actions it stored."""

    @property
    def command_window(self) -> tuple[int, int] | None:
        """``(offset, width)`` of the block in the observation, or None if it has none."""

    def command_values(self, params) -> tuple:
        """``(delay, values)``: entry j of the block at step t is ``values[a_(t - delay + j)]`` for
        ``j < delay`` and ``t - delay + j >= 0``, else 0."""


def command_window_of(env) -> tuple[int, int] | None:
    """The env's ``(offset, width)`` command window, or None."""
    return env.command_window if isinstance(env, HasCommandWindow) else None


def step_metrics_of(env):
    """The env's ``step_metrics`` hook, or one that reports nothing."""
    if isinstance(env, HasStepMetrics):
        return env.step_metrics
    return lambda info, params: {}


def check_environment(env) -> None:
    """Refuse, with a clear message, an object that does not follow :class:`Environment`."""
    if not isinstance(env, Environment):
        missing = [name for name in ("episode_steps", "n_actions", "observation_size", "reset", "step")
                   if not hasattr(env, name)]
        raise TypeError(f"env: {type(env).__name__} does not follow the env contract; missing {missing}")
    for name in ("episode_steps", "n_actions", "observation_size"):
        value = getattr(env, name)
        if int(value) != value or value < 1:
            raise ValueError(f"env.{name}: must be a positive whole number, got {value!r}")
