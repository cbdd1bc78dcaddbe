"""The learner contract: what the trainer may assume of a learner, as a typed Protocol.

The trainer (:mod:`jaxrl_delay.learn.trainer`) owns the loop, the env, the replay and the
targets-as-data; a learner owns its networks, how it acts and how it learns from a replay batch.
Every method (one-step, n-step, delay-shifted, filtered) is a target of the form

    y_t = sum_j w_j r_(t+j)  +  w_boot * V(s_(t+k))

whose reward part and bootstrap weight the replay already holds (:mod:`jaxrl_delay.learn.targets`).
Only the bootstrap value ``V`` is the learner's own: DQN's ``max_a Q_target``, TD3's smaller twin
target critic at the smoothed target action, SAC's soft value. So every learner runs every method
unchanged, and runs of one learner vmap over seeds, delays and methods.

A learner is a static, hashable object (a jit static: shapes and hyperparameters). Its state is a
pytree with at least ``params`` (what :meth:`Learner.greedy` needs: evaluation and checkpoints
read it). Per slot (an episode, or a segment of env steps) the trainer calls::

    live, tables = learner.begin(state, buf, window_values, run, learn)     # once, before the slot
    explore = learner.explore_inputs(key_of, slot, n_slots, shape)      # the slot's exploration draws
    schedule = learner.schedule(slot, n_slots)                          # scalars, logged as metrics
    action = learner.act(live, obs, x, schedule)                        # every env step (x: one draw)
    live, loss, q = learner.update(live, tables, buf, index, key, number)   # every gradient update
    state = learner.end(state, live, slot)                              # once, after the slot

``live`` is whatever the learner carries through a slot's loop (DQN: its parameters as one flat
vector; TD3 and SAC: their whole state). ``tables`` is what it computes once per slot from the
replay, which does not change inside a slot (DQN: the target net's values of every stored
transition). ``index`` holds the sampled flat transition indices (:func:`replay.draw_transitions`),
``key`` is the update's own PRNG key and ``number`` the update's count since learning started: an
*unbatched* integer (it depends only on the slot), so a learner's periodic work (TD3's delayed
actor update) stays a real branch under vmap. ``key_of(stream)`` gives the slot's key for a
random stream (the ids below), derived from the run's seed and the slot index only, so a run
resumed from a checkpoint continues bit for bit.

Hyperparameters the trainer itself reads, every learner's config has: ``gamma`` (the discount
of the targets), ``batch_size`` (transitions per update), ``train_every`` (env steps per training
round), ``updates_per_step`` (gradient updates per training round, that is per ``train_every``
env steps: not per env step), ``learning_starts_episodes`` (slots played before the first update)
and ``buffer_transitions`` (the replay's size in transitions).

Abstention is optional (:class:`CanAbstain`), like the env hooks of
:mod:`jaxrl_delay.envs.contract`: a learner that can abstain has ``abstain``, one that cannot
lacks it. Which learner a config names is :mod:`jaxrl_delay.learn.registry`'s.
"""

from __future__ import annotations

from typing import Any, Callable, Protocol, runtime_checkable

# Stream ids for fold_in (see trainer.run_key): each random quantity has its own stream.
INIT, EXPLORE_UNIFORM, EXPLORE_ACTION, SAMPLE, ENV_STEP, ENV_RESET, EPISODE_PARAMS, UPDATE = 0, 1, 2, 3, 4, 5, 7, 8


@runtime_checkable
class Learner(Protocol):
    """A learner the trainer can run (see the module docstring)."""

    config: Any

    def init(self, key, obs_size: int) -> Any:
        """The learner's state at the start of training (a pytree with ``params``)."""

    def init_params(self, key, obs_size: int) -> Any:
        """Freshly initialised ``params`` only (the chance level scores untrained ones)."""

    def explore_inputs(self, key_of: Callable, slot, n_slots: int, shape: tuple) -> Any:
        """The slot's exploration draws, every leaf with leading axes ``shape`` (rounds, steps)."""

    def schedule(self, slot, n_slots: int) -> dict:
        """The slot's exploration schedule as named scalars (logged as slot metrics)."""

    def act(self, live, obs, explore, schedule: dict):
        """The exploring action at ``obs`` (one env step)."""

    def begin(self, state, buf, window_values, run, learn: bool) -> tuple[Any, Any]:
        """``(live, tables)`` for a slot; ``run``: the run's params (its env params for this slot,
        its target spec, its seed); ``learn`` (static) says whether it will update."""

    def update(self, live, tables, buf, index, key, number) -> tuple[Any, Any, Any]:
        """One gradient update on the sampled transitions: ``(live, loss, mean Q)``."""

    def end(self, state, live, slot) -> Any:
        """The state after the slot (DQN syncs its target network here)."""

    def greedy(self, params, obs):
        """The greedy (evaluation) action at ``obs``."""


@runtime_checkable
class CanAbstain(Protocol):
    """A learner that can abstain: act only where its critic expects acting to help."""

    def abstain(self, params, obs, margin):
        """The greedy action at ``obs``, unless its value exceeds the idle action's (no control: the
        zero force) by at most ``margin * |Q(idle)|``: then the idle action. ``margin`` 0 acts
        wherever the critic prefers acting, ``inf`` never acts."""
