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

Actions are discrete or continuous, a static fact of the env (:func:`is_continuous`):

* discrete (:class:`DiscreteEnvironment`): ``n_actions >= 1``; an action is an int32 scalar in
  ``0 .. n_actions - 1``.
* continuous (:class:`ContinuousEnvironment`): ``action_dim`` is a positive int; an action is a
  float32 array of shape ``(action_dim,)`` in [-1, 1]. The env clips it to [-1, 1] and maps it
  to its own physical range, so a learner needs to know nothing about units or bounds.

An env is continuous exactly when it has a positive ``action_dim`` (:func:`action_dim_of`); an
``n_actions`` it may also have is then ignored, and ``action_dim == 0`` (or none) means discrete.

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
    """An environment the trainer can run (see the module docstring). How its actions look is
    :class:`DiscreteEnvironment` or :class:`ContinuousEnvironment`; :func:`check_environment`
    checks that it is one of them."""

    @property
    def episode_steps(self) -> int:
        """The longest episode the learner plays (static); it ends there by truncation."""

    @property
    def observation_size(self) -> int:
        """Observations are float vectors of this length."""

    def reset(self, key, params) -> tuple[Any, Any]:
        """``(obs, state)`` at the start of an episode."""

    def step(self, key, state, action, params) -> StepResult:
        """``(obs, state, reward, terminated, truncated, info)`` after one action."""


@runtime_checkable
class DiscreteEnvironment(Environment, Protocol):
    """An environment whose actions are the int32 scalars ``0 .. n_actions - 1``."""

    @property
    def n_actions(self) -> int:
        """Actions are the integers ``0 .. n_actions - 1``."""


@runtime_checkable
class ContinuousEnvironment(Environment, Protocol):
    """An environment whose actions are float32 arrays of shape ``(action_dim,)`` in [-1, 1]."""

    @property
    def action_dim(self) -> int:
        """A positive int: the length of the action vector (0 would mean a discrete env)."""


@runtime_checkable
class HasStepMetrics(Protocol):
    """An env whose per-step magnitudes the trainer logs as episode peaks."""

    def step_metrics(self, info: dict, params) -> dict:
        """Scalars of this step (from ``info``); the trainer logs each one's episode maximum."""


@runtime_checkable
class HasCommandWindow(Protocol):
    """An env whose observation holds its own recent actions (the commands in flight), so the
    learner may store observations without them and rebuild them from the actions it stored.
    The rebuild looks values up by action index, so only a discrete env has a window (a
    continuous env's ``command_window`` is None)."""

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


def action_dim_of(env) -> int:
    """The length of a continuous env's action vector, or 0 for a discrete env (one without a
    positive ``action_dim``). A malformed ``action_dim`` raises (see :func:`check_environment`)."""
    value = getattr(env, "action_dim", None)
    if value is None:
        return 0
    if not is_whole(value) or value < 0:
        raise ValueError(f"env.action_dim: must be a whole number >= 0 (0: discrete actions), got {value!r}")
    return int(value)


def is_continuous(env) -> bool:
    """Whether the env takes float actions of shape ``(action_dim,)`` in [-1, 1] (see the module docstring)."""
    return action_dim_of(env) > 0


def check_environment(env) -> None:
    """Refuse, with a clear message, an object that does not follow :class:`Environment` and one
    of :class:`DiscreteEnvironment` (a positive whole ``n_actions``) or :class:`ContinuousEnvironment`
    (a positive whole ``action_dim``)."""
    if not isinstance(env, Environment):
        missing = [name for name in ("episode_steps", "observation_size", "reset", "step") if not hasattr(env, name)]
        raise TypeError(f"env: {type(env).__name__} does not follow the env contract; missing {missing}")
    for name in ("episode_steps", "observation_size"):
        _positive_whole(name, getattr(env, name))
    if is_continuous(env):
        return  # a positive whole action_dim (action_dim_of checked it); n_actions is ignored
    if not hasattr(env, "n_actions"):
        raise TypeError(
            f"env: {type(env).__name__} does not follow the env contract; missing ['n_actions'] "
            f"(a discrete env) or a positive 'action_dim' (a continuous env), got "
            f"action_dim={getattr(env, 'action_dim', None)!r}"
        )
    _positive_whole("n_actions", env.n_actions, " (or give a positive action_dim for continuous actions)")


def is_whole(value) -> bool:
    # bool is an int in Python, but True as a size is a bug, not a 1.
    if isinstance(value, bool):
        return False
    try:
        return int(value) == value
    except (TypeError, ValueError, OverflowError):
        return False


def _positive_whole(name: str, value, hint: str = "") -> None:
    if not is_whole(value) or value < 1:
        raise ValueError(f"env.{name}: must be a positive whole number, got {value!r}{hint}")


@runtime_checkable
class HasDelayFreeState(Protocol):
    """An env whose observation starts with its own delay-free state, followed by the actions in
    flight: what a learner that separates the two (BPQL's critic) needs."""

    @property
    def delay_free_size(self) -> int:
        """How many leading observation entries hold the delay-free state."""

    def delay_of(self, params):
        """The run's delay in env steps (traced)."""
