"""Training as one compiled program over runs: ``make_train(spec) -> (init, train_chunk)``.

A *run* is one (seed, delay, method, ...) combination: its :class:`RunParams` pytree holds
the environment parameters (delay included), the target specification (the method) and the
seed. Runs share shapes, so a whole grid is vmapped in one program and sharded over the
local devices.

Training proceeds in chunks of *slots*. Each chunk is one jitted call; between chunks the host
reports progress, checks for NaN, evaluates and checkpoints. Inside a chunk, a slot is a
``lax.scan`` over training rounds: ``train_every`` environment steps with epsilon-greedy actions,
then ``updates_per_step`` gradient updates. When the slot ends its targets are computed in one go
and it joins the replay. A slot is one of two things (``TrainSpec.segment_steps``):

* an *episode* (the default): one episode of at most ``env.episode_steps`` steps, reset at its
  start. Steps after an early end are played but ignored. Right for envs whose episodes all run
  to the time limit (the structural env): nothing is wasted, and long filters use the FFT.
* a *segment* of exactly ``segment_steps`` env steps: episodes end and restart inside it
  (auto-reset) and carry over to the next segment, so every step is a real one and a budget in
  env steps is exact. Right for envs whose episodes end early (CartPole: 20 steps at first, in a
  500-step limit). Its targets are cut at episode ends and at the segment's end
  (:func:`targets.segment_targets`).

Schedules count slots either way: epsilon decays over ``epsilon_decay_fraction`` of them, learning
starts after ``learning_starts_episodes`` and the target net syncs every
``target_period_episodes``.

The env is known only through its contract (:mod:`jaxrl_delay.envs.contract`): every reset
and step gets its own key, an episode ends at the first ``terminated`` or ``truncated`` step (or
the time limit ``episode_steps``), and targets bootstrap through a truncation but not through a
termination. The learner is the one the agent's config names (:mod:`jaxrl_delay.learn.registry`),
built once with the spec.

Counters that gate work (the episode index: learning starts, target sync, epsilon) are
*unbatched* arguments, so the ``lax.cond`` they drive stays a real branch under vmap
instead of executing both sides. Every random stream is derived with ``fold_in`` from the
run's seed and the episode index, so a chunk's result depends only on its inputs: a run
resumed from a checkpoint continues bit for bit.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from ..envs.contract import (
    Environment,
    action_dim_of,
    check_environment,
    command_window_of,
    step_metrics_of,
)
from . import contract, registry, replay, targets
from .contract import Learner


@struct.dataclass
class RunParams:
    env: Any  # the env's params pytree (delay included)
    target: targets.TargetSpec
    seed: jnp.ndarray  # uint32/int32


@struct.dataclass
class EpisodeCarry:
    """A segment-mode run's unfinished episode, carried from one segment to the next."""

    env_state: Any
    obs: jnp.ndarray
    episode_return: jnp.ndarray  # float32: reward so far
    episode_length: jnp.ndarray  # int32: steps so far


@struct.dataclass
class RunState:
    learner: Any  # the learner's state (dqn.LearnerState, actor_critic.ActorCriticState, ...)
    replay: replay.EpisodeReplay
    carry: EpisodeCarry | None = None  # segment mode only


@dataclasses.dataclass(frozen=True)
class TrainSpec:
    """Everything static about training: shapes and loop structure.

    ``env`` follows :class:`jaxrl_delay.envs.contract.Environment`. ``episode_params``, if given,
    draws each episode's env params from the run's key for that episode and the run's params
    (``episode_params(key, params) -> params``: domain randomisation, e.g. a fresh synthetic
    ground motion every episode); it runs inside the training program, so what an episode trains
    on depends only on the seed and the episode index, never on how episodes are chunked.
    ``store_commands``: where the env's observation holds its commands in flight
    (:class:`jaxrl_delay.envs.contract.HasCommandWindow`), the replay stores them as the actions it
    keeps anyway and rebuilds them when it reads an observation (bit for bit the same numbers;
    False stores whole observations).
    ``segment_steps``: None plays one episode per slot; a number plays slots of that many env
    steps with episodes restarting inside them (see the module docstring). ``n_episodes`` counts
    slots either way.
    ``learner`` is built once, when the spec is, from the agent's config
    (:func:`jaxrl_delay.learn.registry.make_learner`).
    """

    env: Environment
    agent: Any  # the learner's config: the config type of a registered learner (jaxrl_delay.learn.registry)
    n_episodes: int
    episode_params: Callable | None = None
    store_commands: bool = True  # store an env's command window as actions only (see command_window)
    segment_steps: int | None = None
    learner: Learner = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self):
        check_environment(self.env)
        steps = self.slot_steps
        if self.segment_steps is not None:
            if int(self.segment_steps) != self.segment_steps or self.segment_steps < 1:
                raise ValueError(f"segment_steps: must be a positive whole number, got {self.segment_steps!r}")
            if self.episode_params is not None:
                raise ValueError("episode_params: draws params per episode slot; segments (segment_steps="
                                 f"{self.segment_steps}) hold many episodes, so use one or the other")
        if steps % self.agent.train_every:
            raise ValueError(
                f"agent.train_every: must divide the slot's steps ({steps}), got {self.agent.train_every}"
            )
        if self.n_episodes < 1:
            raise ValueError(f"n_episodes: must be at least 1, got {self.n_episodes}")
        object.__setattr__(self, "learner", registry.make_learner(self))  # a frozen field, set once

    @property
    def segments(self) -> bool:
        return self.segment_steps is not None

    @property
    def slot_steps(self) -> int:
        """Env steps per slot: the episode limit, or the segment's length."""
        return self.env.episode_steps if self.segment_steps is None else int(self.segment_steps)

    @property
    def continuous(self) -> bool:
        return action_dim_of(self.env) > 0

    @property
    def capacity_episodes(self) -> int:
        return replay.capacity_in_episodes(self.agent.buffer_transitions, self.slot_steps)

    @property
    def command_window(self) -> replay.CommandWindow | None:
        """The env's commands-in-flight block, which the replay stores as actions only
        (:class:`jaxrl_delay.learn.replay.CommandWindow`; episode slots only), or None."""
        window = command_window_of(self.env) if self.store_commands and not self.segments else None
        return None if window is None else replay.CommandWindow(*window)

    @property
    def stored_obs_size(self) -> int:
        window = self.command_window
        return self.env.observation_size - (0 if window is None else window.width)

    @property
    def action_shape(self) -> tuple:
        """One action as the replay stores it: ``()`` int32 (discrete) or ``(action_dim,)`` float32."""
        dim = action_dim_of(self.env)
        return (dim,) if dim else ()


def run_key(seed, episode, stream):
    key = jax.random.fold_in(jax.random.PRNGKey(seed), episode)
    return jax.random.fold_in(key, stream)


def make_train(spec: TrainSpec):
    """Return ``init(run_params) -> RunState`` and ``train_chunk``, both for ONE run.

    ``train_chunk(state, run_params, first_episode, n_episodes)`` runs ``n_episodes``
    (static) episodes starting at the unbatched integer ``first_episode`` and returns the new
    state and per-episode metrics. vmap both over runs with ``in_axes=(0, 0, None, None)``.
    """
    program = _Program(spec, spec.learner, step_metrics_of(spec.env))
    return program.init, program.train_chunk


@dataclasses.dataclass(frozen=True)
class _Program:
    """The training program of one run, as methods over its static parts."""

    spec: TrainSpec
    learner: Learner
    step_metrics: Callable

    def init(self, run: RunParams) -> RunState:
        spec, obs_size = self.spec, self.spec.env.observation_size
        learner = self.learner.init(run_key(run.seed, 0, contract.INIT), obs_size)
        buf = replay.init(spec.capacity_episodes, spec.slot_steps, spec.stored_obs_size, segments=spec.segments,
                          action_shape=spec.action_shape, action_dtype=jnp.float32 if spec.continuous else jnp.int32)
        carry = None
        if spec.segments:
            obs, env_state = spec.env.reset(run_key(run.seed, 0, contract.ENV_RESET), run.env)
            carry = EpisodeCarry(env_state, obs, jnp.zeros((), jnp.float32), jnp.zeros((), jnp.int32))
        return RunState(learner=learner, replay=buf, carry=carry)

    def stored(self, obs):
        """What the replay keeps of an observation (all of it, unless the env has a command window)."""
        window = self.spec.command_window
        return obs if window is None else window.strip(obs)

    def episode_env(self, run: RunParams, index):
        if self.spec.episode_params is None:
            return run.env
        return self.spec.episode_params(run_key(run.seed, index, contract.EPISODE_PARAMS), run.env)

    def episode_step(self, carry, action, key, env_params):
        """One step of an episode slot: ``carry`` is ``(env_state, obs)``; no reset."""
        env_state, _ = carry
        step = self.spec.env.step(key, env_state, action, env_params)
        next_obs, env_state, reward, terminated, truncated, info = step
        return (env_state, next_obs), (reward, terminated, truncated, self.step_metrics(info, env_params))

    def segment_step(self, carry: EpisodeCarry, action, key, env_params):
        """One step of a segment: an episode that ends (terminated, truncated, or at the time limit
        ``env.episode_steps``) restarts at once, with a reset key folded from the step's key."""
        env = self.spec.env
        next_obs, env_state, reward, terminated, truncated, info = env.step(key, carry.env_state, action, env_params)
        length, episode_return = carry.episode_length + 1, carry.episode_return + reward
        ended = terminated | truncated | (length >= env.episode_steps)
        reset_obs, reset_state = env.reset(jax.random.fold_in(key, contract.ENV_RESET), env_params)
        pick = lambda fresh, going: jnp.where(ended, fresh, going)  # noqa: E731
        carry = EpisodeCarry(jax.tree.map(pick, reset_state, env_state), pick(reset_obs, next_obs),
                             pick(jnp.zeros_like(episode_return), episode_return), pick(0, length))
        finished = (jnp.where(ended, episode_return, 0.0), jnp.where(ended, length, 0))
        return carry, (reward, terminated, ended, self.stored(next_obs), finished, self.step_metrics(info, env_params))

    def play(self, state: RunState, run: RunParams, env_params, index, schedule, learn: bool):
        """The slot's rounds: ``train_every`` env steps, then (if ``learn``) the updates."""
        spec, cfg, learner = self.spec, self.spec.agent, self.learner
        rounds = spec.slot_steps // cfg.train_every
        shape = (rounds, cfg.train_every)
        explore = learner.explore_inputs(lambda stream: run_key(run.seed, index, stream), index, spec.n_episodes,
                                         shape)
        env_keys = jax.random.split(run_key(run.seed, index, contract.ENV_STEP), rounds * cfg.train_every)
        env_keys = env_keys.reshape(shape + env_keys.shape[1:])
        buf = state.replay
        learn = learn and cfg.updates_per_step > 0
        if learn:
            # Every update's sample of this slot, drawn at once: (rounds, updates, batch).
            updates = (rounds, cfg.updates_per_step)
            draws = replay.draw_transitions(buf, run_key(run.seed, index, contract.SAMPLE),
                                            updates + (cfg.batch_size,))
            update_keys = jax.random.split(run_key(run.seed, index, contract.UPDATE), updates)
            # The update's count since learning started: unbatched, like the slot index.
            numbers = ((index - cfg.learning_starts_episodes) * rounds * cfg.updates_per_step
                       + jnp.arange(rounds * cfg.updates_per_step, dtype=jnp.int32).reshape(updates))
            window_values = None if spec.command_window is None else spec.env.command_values(env_params)
        else:
            draws = update_keys = numbers = jnp.zeros((rounds, 0), jnp.int32)
            window_values = None
        live, tables = learner.begin(state.learner, buf, window_values, run.replace(env=env_params), learn)
        if spec.segments:
            env_carry, env_step, obs_of = state.carry, self.segment_step, lambda c: c.obs
        else:
            obs0, env_state = spec.env.reset(run_key(run.seed, index, contract.ENV_RESET), env_params)
            env_carry, env_step, obs_of = (env_state, obs0), self.episode_step, lambda c: c[1]

        def round_body(carry, xs):
            env_carry, live = carry
            explore_block, key_block, round_draws, round_keys, round_numbers = xs

            def step_body(env_carry, x):
                explore_x, key = x
                obs = obs_of(env_carry)
                action = learner.act(live, obs, explore_x, schedule)
                env_carry, out = env_step(env_carry, action, key, env_params)
                return env_carry, (self.stored(obs), action, out)

            env_carry, out = jax.lax.scan(step_body, env_carry, (explore_block, key_block))
            if not learn:
                return (env_carry, live), (out, jnp.float32(jnp.nan), jnp.float32(jnp.nan))

            def one(live, x):
                live, loss, q = learner.update(live, tables, buf, *x)
                return live, (loss, q)

            live, (loss, q) = jax.lax.scan(one, live, (round_draws, round_keys, round_numbers))
            return (env_carry, live), (out, jnp.mean(loss), jnp.mean(q))

        (env_carry, live), (out, loss, q) = jax.lax.scan(
            round_body, (env_carry, live), (explore, env_keys, draws, update_keys, numbers))
        return live, env_carry, out, loss, q

    def close_episode(self, state: RunState, run: RunParams, env_carry, out):
        """An episode slot's targets and replay entry, and its metrics."""
        steps = self.spec.slot_steps
        obs, actions, (rewards, terminated, truncated, step_metrics) = jax.tree.map(
            lambda x: x.reshape((steps,) + x.shape[2:]), out)
        obs = jnp.concatenate([obs, self.stored(env_carry[1])[None]], axis=0)
        length, ended_by_termination = _episode_end(terminated, truncated)
        partial, boot_index, boot_weight = targets.episode_targets(rewards, run.target, ended_by_termination, length)
        new_replay = replay.add_episode(state.replay, obs, actions, partial, boot_index, boot_weight, length)
        played = jnp.arange(steps) < length
        episode_return = jnp.sum(jnp.where(played, rewards, 0.0))
        metrics = {
            "mean_reward": episode_return / length,
            "return": episode_return,
            "length": length,
            **{f"peak_{name}": jnp.max(jnp.where(played, v, -jnp.inf)) for name, v in step_metrics.items()},
        }
        return state.replace(replay=new_replay), metrics

    def close_segment(self, state: RunState, run: RunParams, env_carry: EpisodeCarry, out):
        """A segment's targets and replay entry, its metrics (``return`` and ``length``: the mean of
        the episodes that ended in it, NaN if none did; ``episodes``: how many) and the carry."""
        steps = self.spec.slot_steps
        obs, actions, (rewards, terminated, ended, next_obs, finished, step_metrics) = jax.tree.map(
            lambda x: x.reshape((steps,) + x.shape[2:]), out)
        partial, boot_index, boot_weight = targets.segment_targets(rewards, run.target, terminated, ended)
        new_replay = replay.add_episode(state.replay, jnp.concatenate([obs, next_obs], axis=0), actions, partial,
                                        boot_index, boot_weight, steps)
        count = jnp.sum(ended.astype(jnp.int32))
        mean_of = lambda x: jnp.where(count > 0, jnp.sum(x) / jnp.maximum(count, 1), jnp.nan)  # noqa: E731
        metrics = {
            "mean_reward": jnp.mean(rewards),
            "return": mean_of(finished[0]),
            "length": mean_of(finished[1].astype(jnp.float32)),
            "episodes": count,
            **{f"peak_{name}": jnp.max(v) for name, v in step_metrics.items()},
        }
        return state.replace(replay=new_replay, carry=env_carry), metrics

    def episode(self, state: RunState, run: RunParams, index):
        cfg = self.spec.agent
        schedule = self.learner.schedule(index, self.spec.n_episodes)
        learning = index >= cfg.learning_starts_episodes
        env_params = self.episode_env(run, index)
        # ``learning`` depends only on the unbatched slot index, so under vmap this cond
        # stays a branch: slots before learning starts skip the updates.
        live, env_carry, out, loss, q = jax.lax.cond(
            learning,
            lambda: self.play(state, run, env_params, index, schedule, True),
            lambda: self.play(state, run, env_params, index, schedule, False),
        )
        close = self.close_segment if self.spec.segments else self.close_episode
        state, metrics = close(state, run, env_carry, out)
        learner = self.learner.end(state.learner, live, index)
        metrics.update({
            "loss": jnp.where(learning, loss.mean(), jnp.nan),
            "q_mean": jnp.where(learning, q.mean(), jnp.nan),
            **schedule,
        })
        return state.replace(learner=learner), metrics

    def train_chunk(self, state: RunState, run: RunParams, first_episode, n_episodes: int, trips=None):
        """``n_episodes`` (static) sizes the metrics; ``trips`` (traced, equal to it; default: the
        static value) is the loop's trip count. Passed traced, the compiler cannot tell a chunk of
        one episode from any other: XLA removes loops it knows run once, and the fusions it then
        picks round differently, so a one-episode chunk would not repeat a longer one bit for bit."""
        trips = n_episodes if trips is None else trips
        _, like = jax.eval_shape(self.episode, state, run, first_episode)
        metrics = jax.tree.map(lambda s: jnp.zeros((n_episodes,) + s.shape, s.dtype), like)

        def body(i, carry):
            state, metrics = carry
            state, m = self.episode(state, run, first_episode + i)
            return state, jax.tree.map(lambda buf, x: buf.at[i].set(x), metrics, m)

        return jax.lax.fori_loop(0, trips, body, (state, metrics))


def _episode_end(terminated, truncated):
    """``(length, terminated)`` of an episode from its per-step flags (T,): it ends at the first
    step that reports either, or at the time limit T (truncated)."""
    steps = terminated.shape[0]
    done = terminated | truncated
    last = jnp.where(jnp.any(done), jnp.argmax(done), steps - 1)
    return (last + 1).astype(jnp.int32), terminated[last] & jnp.any(done)


def make_batched(spec: TrainSpec, devices=None):
    """jit(shard_map(vmap(...))) versions of init and train_chunk over a leading run axis.

    The run axis is split over ``devices`` (default: all local devices) with ``shard_map``:
    runs never communicate, and an explicit per-device program keeps XLA's partitioner from
    inserting collectives (with plain sharded inputs it did, and ran 2.6x slower on two CPU
    devices). The number of runs must be a multiple of the device count (see
    :func:`pad_runs`). A device with more than ``_GROUP_MAX`` runs trains them in equal
    groups one after the other (``lax.map`` over groups, vmap within one), which keeps each
    update's arrays in cache. ``train_chunk(states, runs, first_episode, n_episodes)`` donates
    ``states``.
    """
    from jax.sharding import Mesh
    from jax.sharding import PartitionSpec as P

    init, train_chunk = make_train(spec)
    devices = jax.local_devices() if devices is None else devices
    mesh = Mesh(np.array(devices), ("runs",))
    runs_axis = P("runs")

    def sharded(fn, in_specs):
        return jax.shard_map(fn, mesh=mesh, in_specs=in_specs, out_specs=runs_axis, check_vma=False)

    batched_init = jax.jit(sharded(jax.vmap(init), (runs_axis,)))

    def chunk(states, runs, first_episode, n_episodes, trips):
        def body(st, rn, first, trips):
            def vmapped(s, r):
                return jax.vmap(train_chunk, in_axes=(0, 0, None, None, None))(s, r, first, n_episodes, trips)

            local = jax.tree.leaves(rn)[0].shape[0]
            groups = _groups(local)
            if groups == 1:
                return vmapped(st, rn)
            # Runs in groups of at most _GROUP_MAX per device, one group after the other: the
            # per-update arrays of a small group stay in cache (60 runs at once on one device
            # ran 20 % slower per step than 15).
            split = lambda x: x.reshape((groups, local // groups) + x.shape[1:])  # noqa: E731
            out = jax.lax.map(lambda a: vmapped(*a), jax.tree.map(split, (st, rn)))
            return jax.tree.map(lambda x: x.reshape((local,) + x.shape[2:]), out)

        return sharded(body, (runs_axis, runs_axis, P(), P()))(states, runs, first_episode, trips)

    jitted = jax.jit(chunk, static_argnums=3, donate_argnums=0)

    def batched_chunk(states, runs, first_episode, n_episodes: int):
        return jitted(states, runs, first_episode, n_episodes, jnp.int32(n_episodes))

    batched_chunk.jitted = jitted  # (states, runs, first_episode, n_episodes, trips): for AOT lowering
    return batched_init, batched_chunk


_GROUP_MAX = 16


def _groups(local_runs: int) -> int:
    """How many sequential groups a device splits its runs into: the fewest that divide them
    evenly with at most _GROUP_MAX runs each (a prime count above it stays one group)."""
    for groups in range(-(-local_runs // _GROUP_MAX), local_runs + 1):
        if local_runs % groups == 0 and local_runs // groups <= _GROUP_MAX:
            return groups if local_runs // groups > 1 else 1
    return 1


def padded_run_count(n_runs: int, n_devices: int) -> int:
    """The run count to pad ``n_runs`` to: a multiple of the device count whose per-device share
    is at most ``_GROUP_MAX`` or splits into equal groups of at most ``_GROUP_MAX`` runs. A prime share
    above ``_GROUP_MAX`` (83 runs per device for a 165-run grid) would train as one large group,
    measured 1.75x slower per step than groups of 14; one padding run fixes that."""
    share = -(-n_runs // n_devices)
    while share // _groups(share) > _GROUP_MAX:
        share += 1
    return share * n_devices


def pad_runs(runs, multiple: int):
    """Repeat the last run so the run count is a multiple of ``multiple``; returns (runs, n_real)."""
    n = jax.tree.leaves(runs)[0].shape[0]
    extra = (-n) % multiple
    if extra:
        runs = jax.tree.map(lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], extra, axis=0)]), runs)
    return runs, n
