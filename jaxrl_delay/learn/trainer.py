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

During an episode the replay and the target network do not change (the episode joins the
replay, and the target net syncs, when it ends). So the episode draws all its updates'
samples at its start, and computes the target net's part of the target for every stored
transition in one pass over the replay (large matmuls) instead of once per sampled batch;
the update loop then gathers (observation, action, target) rows and takes the gradient
step. Inside the loop the online parameters and the optimiser state are flat vectors (see
:class:`jaxrl_delay.learn.dqn.FlatParams`). The step is the one :func:`jaxrl_delay.learn.dqn.update`
takes, up to float rounding.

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

from ..envs.structural import Env, EnvParams
from . import dqn, replay, targets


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


# Observations up to this size are copied into the per-episode sample table beside the
# action and the target (one gather per update); larger ones (observe_pending) are gathered
# from the replay itself, so the table never duplicates a large observation array.
_PACK_OBS_MAX = 64
# Precompute the target net's values for the whole replay when it holds at most this many
# times the transitions an episode samples (per row, the large matmuls of the precomputation
# cost about what the per-batch ones do; above the ratio, per-batch evaluation does less work).
_PRECOMPUTE_MAX_RATIO = 1.5


def make_train(spec: TrainSpec):
    """Return ``init(run_params) -> RunState`` and ``train_chunk``, both for ONE run.

    ``train_chunk(state, run_params, first_episode, n_episodes)`` runs ``n_episodes``
    (static) episodes starting at the unbatched integer ``first_episode`` and returns the new
    state and per-episode metrics. vmap both over runs with ``in_axes=(0, 0, None, None)``.
    ``train_chunk.check_step(learner, replay, index)`` is one update of the same program on the
    flat transition indices ``index``, for comparison with :func:`jaxrl_delay.learn.dqn.update`.
    """
    env, cfg = spec.env, spec.agent
    network = spec.network
    optimizer = dqn.make_optimizer(cfg)
    steps = env.episode_steps
    rounds = steps // cfg.train_every
    obs_size = env.observation_size
    act = cfg.activation
    pack_obs = obs_size <= _PACK_OBS_MAX
    params_shape = jax.eval_shape(network.init, jax.random.PRNGKey(0), jnp.zeros((obs_size,), jnp.float32))
    flat = dqn.FlatParams.of(params_shape)

    def init(run: RunParams) -> RunState:
        key = run_key(run.seed, 0, _INIT)
        params = network.init(key, jnp.zeros((obs_size,), jnp.float32))
        learner = dqn.LearnerState(params=params, target_params=params, opt_state=optimizer.init(params))
        buf = replay.init(spec.capacity_episodes, steps, obs_size)
        return RunState(learner=learner, replay=buf)

    # The target net's part of the targets: computed for every stored transition once per
    # episode (``precompute``: one pass over the replay in large matmuls), or per sampled batch
    # inside the update loop when the replay holds many more transitions than an episode samples.
    samples = rounds * cfg.updates_per_step * cfg.batch_size
    precompute = spec.capacity_episodes * (steps + 1) <= _PRECOMPUTE_MAX_RATIO * samples

    def sample_tables(buf: replay.EpisodeReplay, target_params):
        """What every update of this episode samples from, built once per episode.

        The replay and the target net are fixed during an episode (the episode joins the
        replay, and the target net syncs, when it ends). Rows are flat transitions e * T + t:
        (observation,) action, and either the whole target ``partial_return + bootstrap_weight
        * max_a Q_target(s_boot, a)`` (``precompute``, plain DQN) or its parts. For double DQN
        with ``precompute``, Q_target(s, .) of every stored state.
        """
        n = buf.actions.size
        columns = [buf.obs[:, :steps].reshape(n, obs_size)] if pack_obs else []
        columns.append(buf.actions.reshape(n, 1).astype(jnp.float32))
        layers = dqn.dense_layers(target_params)
        if precompute and not cfg.double:

            def target(obs, boot, partial, weight):
                next_value = dqn.max_q(layers, obs, act)
                return partial + weight * next_value[boot]

            columns.append(replay.per_episode(target, buf).reshape(n, 1))
            return {"rows": jnp.concatenate(columns, axis=1)}
        columns += [buf.partial_return.reshape(n, 1), buf.bootstrap_weight.reshape(n, 1)]
        tables = {"rows": jnp.concatenate(columns, axis=1), "boot": replay.bootstrap_obs_index(buf)}
        if precompute:
            q_next = replay.per_episode(lambda obs, *_: dqn.q_values(layers, obs, act), buf)
            tables["q_target"] = q_next.reshape(-1, q_next.shape[-1])
        return tables

    def update(theta, opt_state, tables, buf, target_params, index):
        """One gradient step on the transitions ``index`` (flat, see replay.draw_transitions)."""
        rows = tables["rows"][index]
        if pack_obs:
            obs, rows = rows[:, :obs_size], rows[:, obs_size:]
        else:
            obs = replay.flat_obs(buf)[replay.obs_index(buf, index)]
        actions = rows[:, 0].astype(jnp.int32)
        if precompute and not cfg.double:
            target = rows[:, 1]
        else:
            boot = tables["boot"][index]
            boot_obs = replay.flat_obs(buf)[boot]
            if not cfg.double:
                next_value = dqn.max_q(dqn.dense_layers(target_params), boot_obs, act)
                target = rows[:, 1] + rows[:, 2] * next_value
            else:
                if precompute:
                    q_next = tables["q_target"][boot]
                else:
                    q_next = dqn.q_values(dqn.dense_layers(target_params), boot_obs, act)
                target = dqn.double_target(flat.layers(theta), rows[:, 1], rows[:, 2], q_next, boot_obs, act)
        return dqn.flat_update(theta, opt_state, flat, obs, actions, target, optimizer, cfg)

    def check_step(learner: dqn.LearnerState, buf: replay.EpisodeReplay, index):
        """One update of this program's fast path on the flat transitions ``index`` (batch,),
        for comparison with ``dqn.update`` on ``replay.batch_at(buf, index)``."""
        tables = sample_tables(buf, learner.target_params)
        theta, opt_state, loss, q = update(
            flat.pack(learner.params), flat.pack_state(learner.opt_state), tables, buf, learner.target_params, index
        )
        learner = learner.replace(params=flat.unpack(theta, learner.params),
                                  opt_state=flat.unpack_state(opt_state, learner.opt_state))
        return learner, loss, q

    def play(state: RunState, run: RunParams, index, eps, learn: bool):
        """The episode's rounds: ``train_every`` env steps, then (if ``learn``) the updates."""
        uniform = jax.random.uniform(run_key(run.seed, index, _EXPLORE_U), (rounds, cfg.train_every))
        random_actions = jax.random.randint(
            run_key(run.seed, index, _EXPLORE_A), (rounds, cfg.train_every), 0, env.n_actions
        )
        buf = state.replay
        learn = learn and cfg.updates_per_step > 0
        if learn:
            # Every update's sample of this episode, drawn at once: (rounds, updates, batch).
            draws = replay.draw_transitions(
                buf, run_key(run.seed, index, _SAMPLE), (rounds, cfg.updates_per_step, cfg.batch_size)
            )
            tables = sample_tables(buf, state.learner.target_params)
        else:
            draws = jnp.zeros((rounds, 0), jnp.int32)
        obs0, env_state = env.reset(None, run.env)

        def round_body(carry, xs):
            env_state, obs, theta, opt_state = carry
            u_block, a_block, round_draws = xs
            layers = flat.layers(theta)

            def step_body(c, x):
                env_state, obs = c
                u, random_action = x
                q = dqn.q_values(layers, obs, act, last_transposed=True)
                action = dqn.epsilon_greedy(q, eps, u, random_action)
                next_obs, env_state, reward, _, _, info = env.step(None, env_state, action, run.env)
                summary = env.peak_summary(info, run.env)
                return (env_state, next_obs), (obs, action, reward, summary)

            (env_state, obs), out = jax.lax.scan(step_body, (env_state, obs), (u_block, a_block))
            if not learn:
                return (env_state, obs, theta, opt_state), (out, jnp.float32(jnp.nan), jnp.float32(jnp.nan))

            def one(c, index):
                theta, opt_state, loss, q = update(*c, tables, buf, state.learner.target_params, index)
                return (theta, opt_state), (loss, q)

            (theta, opt_state), (loss, q) = jax.lax.scan(one, (theta, opt_state), round_draws)
            return (env_state, obs, theta, opt_state), (out, jnp.mean(loss), jnp.mean(q))

        learner = state.learner
        carry = (env_state, obs0, flat.pack(learner.params), flat.pack_state(learner.opt_state))
        (_, last_obs, theta, opt_state), (out, loss, q) = jax.lax.scan(
            round_body, carry, (uniform, random_actions, draws)
        )
        params = flat.unpack(theta, learner.params)
        opt_state = flat.unpack_state(opt_state, learner.opt_state)
        return params, opt_state, last_obs, out, loss, q

    def episode(state: RunState, run: RunParams, index):
        eps = dqn.epsilon(cfg, index, spec.n_episodes)
        learning = index >= cfg.learning_starts_episodes
        # ``learning`` depends only on the unbatched episode index, so under vmap this cond
        # stays a branch: episodes before learning starts skip the updates.
        params, opt_state, last_obs, out, loss, q = jax.lax.cond(
            learning, lambda: play(state, run, index, eps, True), lambda: play(state, run, index, eps, False)
        )
        learner = state.learner.replace(params=params, opt_state=opt_state)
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

    train_chunk.check_step = check_step  # for benchmarks/tests: the update, one step at a time
    return init, train_chunk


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

    def chunk(states, runs, first_episode, n_episodes):
        def body(st, rn, first):
            def vmapped(s, r):
                return jax.vmap(train_chunk, in_axes=(0, 0, None, None))(s, r, first, n_episodes)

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

        return sharded(body, (runs_axis, runs_axis, P()))(states, runs, first_episode)

    batched_chunk = jax.jit(chunk, static_argnums=3, donate_argnums=0)
    return batched_init, batched_chunk


_GROUP_MAX = 16


def _groups(local_runs: int) -> int:
    """How many sequential groups a device splits its runs into: the fewest that divide them
    evenly with at most _GROUP_MAX runs each (a prime count above it stays one group)."""
    for groups in range(-(-local_runs // _GROUP_MAX), local_runs + 1):
        if local_runs % groups == 0 and local_runs // groups <= _GROUP_MAX:
            return groups if local_runs // groups > 1 else 1
    return 1


def pad_runs(runs, multiple: int):
    """Repeat the last run so the run count is a multiple of ``multiple``; returns (runs, n_real)."""
    n = jax.tree.leaves(runs)[0].shape[0]
    extra = (-n) % multiple
    if extra:
        runs = jax.tree.map(lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], extra, axis=0)]), runs)
    return runs, n
