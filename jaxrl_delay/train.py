"""Training as one compiled program over runs: ``make_train(spec) -> (init, train_chunk)``.

A *run* is one (seed, delay, method, ...) combination: its :class:`RunParams` pytree holds
the environment parameters (delay included), the target specification (the method) and the
seed. Runs share shapes, so a whole grid is vmapped in one program and sharded over the
local devices.

Training proceeds in chunks of whole episodes. Each chunk is one jitted call; between
chunks the host reports progress, checks for NaN, evaluates and checkpoints. Inside a
chunk, an episode is a ``lax.scan`` over training rounds: ``train_every`` environment steps
with epsilon-greedy actions, then ``updates_per_step`` gradient updates. When the episode
ends its targets are computed in one go and the episode joins the replay.

Counters that gate work (the episode index: learning starts, target sync, epsilon) are
*unbatched* arguments, so the ``lax.cond`` they drive stays a real branch under vmap
instead of executing both sides. Every random stream is derived with ``fold_in`` from the
run's seed and the episode index, so a chunk's result depends only on its inputs: a run
resumed from a checkpoint continues bit for bit.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from . import dqn, replay, targets
from .env import Env, EnvParams


@struct.dataclass
class RunParams:
    env: EnvParams
    target: targets.TargetSpec
    seed: jnp.ndarray  # uint32/int32


@struct.dataclass
class RunState:
    learner: dqn.LearnerState
    replay: replay.EpisodeReplay


@dataclasses.dataclass(frozen=True)
class TrainSpec:
    """Everything static about training: shapes and loop structure."""

    env: Env
    agent: dqn.DQNConfig
    n_episodes: int

    def __post_init__(self):
        steps = self.env.episode_steps
        if steps % self.agent.train_every:
            raise ValueError(
                f"agent.train_every: must divide env.episode_steps ({steps}), got {self.agent.train_every}"
            )
        if self.n_episodes < 1:
            raise ValueError(f"n_episodes: must be at least 1, got {self.n_episodes}")

    @property
    def network(self) -> dqn.QNetwork:
        return dqn.QNetwork(self.agent.hidden, self.env.n_actions, self.agent.activation)

    @property
    def capacity_episodes(self) -> int:
        return replay.capacity_in_episodes(self.agent.buffer_transitions, self.env.episode_steps)


# Stream ids for fold_in: each random quantity has its own stream.
_INIT, _EXPLORE_U, _EXPLORE_A, _SAMPLE = 0, 1, 2, 3


def run_key(seed, episode, stream):
    key = jax.random.fold_in(jax.random.PRNGKey(seed), episode)
    return jax.random.fold_in(key, stream)


def make_train(spec: TrainSpec):
    """Return ``init(run_params) -> RunState`` and ``train_chunk``, both for ONE run.

    ``train_chunk(state, run_params, first_episode, n_episodes)`` runs ``n_episodes``
    (static) episodes starting at the unbatched integer ``first_episode`` and returns the new
    state and per-episode metrics. vmap both over runs with ``in_axes=(0, 0, None, None)``.
    """
    env, cfg = spec.env, spec.agent
    network = spec.network
    optimizer = dqn.make_optimizer(cfg)
    steps = env.episode_steps
    rounds = steps // cfg.train_every

    def init(run: RunParams) -> RunState:
        key = run_key(run.seed, 0, _INIT)
        params = network.init(key, jnp.zeros((env.observation_size,), jnp.float32))
        learner = dqn.LearnerState(params=params, target_params=params, opt_state=optimizer.init(params))
        buf = replay.init(spec.capacity_episodes, steps, env.observation_size)
        return RunState(learner=learner, replay=buf)

    def train_round(learner, key, buf):
        def one(learner, k):
            batch = replay.sample(buf, k, cfg.batch_size)
            learner, loss, q = dqn.update(learner, batch, network, optimizer, cfg)
            return learner, (loss, q)

        keys = jax.random.split(key, cfg.updates_per_step)
        learner, (loss, q) = jax.lax.scan(one, learner, keys)
        return learner, jnp.mean(loss), jnp.mean(q)

    def episode(state: RunState, run: RunParams, index):
        eps = dqn.epsilon(cfg, index, spec.n_episodes)
        uniform = jax.random.uniform(run_key(run.seed, index, _EXPLORE_U), (rounds, cfg.train_every))
        random_actions = jax.random.randint(
            run_key(run.seed, index, _EXPLORE_A), (rounds, cfg.train_every), 0, env.n_actions
        )
        sample_key = run_key(run.seed, index, _SAMPLE)
        learning = index >= cfg.learning_starts_episodes
        obs0, env_state = env.reset(None, run.env)

        def round_body(carry, xs):
            env_state, obs, learner = carry
            u_block, a_block, r = xs

            def step_body(c, x):
                env_state, obs = c
                u, random_action = x
                action = dqn.epsilon_greedy(network.apply(learner.params, obs), eps, u, random_action)
                next_obs, env_state, reward, _, _, info = env.step(None, env_state, action, run.env)
                summary = env.peak_summary(info, run.env)
                return (env_state, next_obs), (obs, action, reward, summary)

            (env_state, obs), out = jax.lax.scan(step_body, (env_state, obs), (u_block, a_block))
            # Before learning starts the round still runs and its result is discarded: a
            # lax.cond here would copy the replay (its operand) every round on XLA:CPU.
            trained, loss, q = train_round(learner, jax.random.fold_in(sample_key, r), state.replay)
            learner = jax.tree.map(lambda new, old: jnp.where(learning, new, old), trained, learner)
            return (env_state, obs, learner), (out, loss, q)

        (env_state, last_obs, learner), (out, loss, q) = jax.lax.scan(
            round_body,
            (env_state, obs0, state.learner),
            (uniform, random_actions, jnp.arange(rounds)),
        )
        obs, actions, rewards, summary = jax.tree.map(lambda x: x.reshape((steps,) + x.shape[2:]), out)
        obs = jnp.concatenate([obs, last_obs[None]], axis=0)
        partial, boot_index, boot_weight = targets.episode_targets(rewards, run.target, False)
        new_replay = replay.add_episode(state.replay, obs, actions, partial, boot_index, boot_weight)
        sync = (index + 1) % cfg.target_period_episodes == 0
        learner = learner.replace(
            target_params=jax.lax.cond(sync, lambda: learner.params, lambda: learner.target_params)
        )
        metrics = {
            "mean_reward": rewards.mean(),
            "return": rewards.sum(),
            **{f"peak_{name}": values.max(axis=0) for name, values in summary.items()},
            "loss": jnp.where(learning, loss.mean(), jnp.nan),
            "q_mean": jnp.where(learning, q.mean(), jnp.nan),
            "epsilon": eps,
        }
        return RunState(learner=learner, replay=new_replay), metrics

    def train_chunk(state: RunState, run: RunParams, first_episode, n_episodes: int):
        def body(state, i):
            return episode(state, run, first_episode + i)

        return jax.lax.scan(body, state, jnp.arange(n_episodes))

    return init, train_chunk


def make_batched(spec: TrainSpec, devices=None):
    """jit(shard_map(vmap(...))) versions of init and train_chunk over a leading run axis.

    The run axis is split over ``devices`` (default: all local devices) with ``shard_map``:
    runs never communicate, and an explicit per-device program keeps XLA's partitioner from
    inserting collectives (with plain sharded inputs it did, and ran 2.6x slower on two CPU
    devices). The number of runs must be a multiple of the device count (see
    :func:`pad_runs`). ``train_chunk(states, runs, first_episode, n_episodes)`` donates
    ``states``.
    """
    from jax.sharding import Mesh, PartitionSpec as P

    init, train_chunk = make_train(spec)
    devices = jax.local_devices() if devices is None else devices
    mesh = Mesh(np.array(devices), ("runs",))
    runs_axis = P("runs")

    def sharded(fn, in_specs):
        return jax.shard_map(fn, mesh=mesh, in_specs=in_specs, out_specs=runs_axis, check_vma=False)

    batched_init = jax.jit(sharded(jax.vmap(init), (runs_axis,)))

    def chunk(states, runs, first_episode, n_episodes):
        body = lambda st, rn, first: jax.vmap(train_chunk, in_axes=(0, 0, None, None))(  # noqa: E731
            st, rn, first, n_episodes
        )
        return sharded(body, (runs_axis, runs_axis, P()))(states, runs, first_episode)

    batched_chunk = jax.jit(chunk, static_argnums=3, donate_argnums=0)
    return batched_init, batched_chunk


def pad_runs(runs, multiple: int):
    """Repeat the last run so the run count is a multiple of ``multiple``; returns (runs, n_real)."""
    n = jax.tree.leaves(runs)[0].shape[0]
    extra = (-n) % multiple
    if extra:
        runs = jax.tree.map(lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], extra, axis=0)]), runs)
    return runs, n
