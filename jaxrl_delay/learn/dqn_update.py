"""One DQN update on the episode replay, arranged for XLA:CPU: the DQN learner's update.

During an episode the replay and the target network do not change (the episode joins the
replay, and the target net syncs, when it ends). So each episode builds, once, the *tables*
every update of that episode samples from, and each update gathers its rows and takes one
gradient step (:func:`jaxrl_delay.learn.dqn.flat_update`) on

    mean loss(Q(s_t, a_t) - y_t),   y_t = partial_return_t + bootstrap_weight_t * V_target(s_boot(t))

which is the plain DQN step on the same batch, up to float rounding (a test checks it against
a plain reference update written in the test).

Two choices are fixed when the learner is built (:func:`jaxrl_delay.learn.dqn_learner.make_update`),
each by picking one implementation:

* the *target source*: where ``y_t`` comes from. :class:`PrecomputedTarget` computes ``y`` of
  every stored transition once per episode in large matmuls; :class:`BatchTarget` evaluates
  the target net on each sampled batch (cheaper when the replay is much larger than what an
  episode samples). Each has a double-DQN variant, whose value at the bootstrap state is the
  target net's Q at the *online* net's argmax, so it needs the online parameters of the step.
* the *observation source*: small observations are copied into the table beside the action
  and the target (one gather per update, :class:`PackedObs`); large ones (e.g. the forces in
  flight, about 1000 inputs) are gathered from the replay itself (:class:`ReplayObs`), so the
  table never duplicates a large observation array.

Where the env's observation holds the commands in flight (:class:`replay.CommandWindow`), the
replay stores the observations without them and the update reads them through a
:class:`WindowView`, which rebuilds the block from the stored actions; otherwise through
:class:`StoredView` (the stored rows as they are). The rebuilt rows are the env's own, bit for bit.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from . import dqn, replay

# Observations up to this size are packed into the per-episode table (see the module docstring).
PACK_OBS_MAX = 64
# Precompute the target net's values for the whole replay when it holds at most this many times
# the transitions an episode samples (per row, the large matmuls of the precomputation cost about
# what the per-batch ones do; above the ratio, per-batch evaluation does less work).
PRECOMPUTE_MAX_RATIO = 1.5


def _columns(buf: replay.EpisodeReplay, *arrays):
    n = buf.actions.size
    return [a.reshape(n, -1).astype(jnp.float32) for a in arrays]


@dataclasses.dataclass(frozen=True)
class StoredView:
    """Observations as the replay stores them."""

    def complete(self, stored, rows, buf: replay.EpisodeReplay, window_values):
        return stored

    def expand(self, window_values):
        return None


@dataclasses.dataclass(frozen=True)
class WindowView:
    """Observations whose commands in flight are rebuilt from the stored actions;
    ``window_values``: the run's ``(delay, values)``."""

    window: replay.CommandWindow

    def complete(self, stored, rows, buf: replay.EpisodeReplay, window_values):
        return self.window.complete(stored, rows, buf, *window_values)

    def expand(self, window_values):
        return lambda obs, actions: self.window.episode(obs, actions, *window_values)


@dataclasses.dataclass(frozen=True)
class Reader:
    """One episode's access to the replay's observations (the view and the run's window values)."""

    view: object
    buf: replay.EpisodeReplay
    window_values: object

    def rows(self, rows):
        """Full observations of rows of :func:`replay.flat_obs`."""
        return self.complete(replay.flat_obs(self.buf)[rows], rows)

    def complete(self, stored, rows):
        """Full observations from the stored columns of those rows."""
        return self.view.complete(stored, rows, self.buf, self.window_values)

    def per_episode(self, fn):
        return replay.per_episode(fn, self.buf, self.view.expand(self.window_values))


@dataclasses.dataclass(frozen=True)
class PackedObs:
    """Observations (as stored) copied into the table's leading columns."""

    obs_size: int

    def columns(self, reader: Reader):
        return _columns(reader.buf, replay.acting_obs(reader.buf))

    def split(self, rows, reader: Reader, index):
        stored = rows[:, :self.obs_size]
        return reader.complete(stored, replay.obs_index(reader.buf, index)), rows[:, self.obs_size:]


@dataclasses.dataclass(frozen=True)
class ReplayObs:
    """Observations gathered from the replay at each update."""

    def columns(self, reader: Reader):
        return []

    def split(self, rows, reader: Reader, index):
        return reader.rows(replay.obs_index(reader.buf, index)), rows


@dataclasses.dataclass(frozen=True)
class PrecomputedTarget:
    """``y`` of every stored transition, computed once per episode from the target net."""

    activation: str

    def tables(self, reader: Reader, target_params):
        layers = dqn.dense_layers(target_params)

        def target(obs, boot, partial, weight):
            return partial + weight * dqn.max_q(layers, obs, self.activation)[boot]

        return _columns(reader.buf, reader.per_episode(target)), {}

    def target(self, rows, extra, reader: Reader, index, theta_layers, target_params):
        return rows[:, 0]


@dataclasses.dataclass(frozen=True)
class PrecomputedDoubleTarget:
    """Double DQN: the target net's Q of every stored state, once per episode; the online
    argmax at the bootstrap state, per batch."""

    activation: str

    def tables(self, reader: Reader, target_params):
        buf, layers = reader.buf, dqn.dense_layers(target_params)
        q_next = reader.per_episode(lambda obs, *_: dqn.q_values(layers, obs, self.activation))
        extra = {"boot": replay.bootstrap_obs_index(buf), "q_target": q_next.reshape(-1, q_next.shape[-1])}
        return _columns(buf, buf.partial_return, buf.bootstrap_weight), extra

    def target(self, rows, extra, reader: Reader, index, theta_layers, target_params):
        boot = extra["boot"][index]
        boot_obs = reader.rows(boot)
        return dqn.double_target(theta_layers, rows[:, 0], rows[:, 1], extra["q_target"][boot], boot_obs,
                                 self.activation)


@dataclasses.dataclass(frozen=True)
class BatchTarget:
    """``y`` from the target net evaluated on each sampled batch's bootstrap states."""

    activation: str

    def tables(self, reader: Reader, target_params):
        buf = reader.buf
        return _columns(buf, buf.partial_return, buf.bootstrap_weight), {"boot": replay.bootstrap_obs_index(buf)}

    def target(self, rows, extra, reader: Reader, index, theta_layers, target_params):
        boot_obs = reader.rows(extra["boot"][index])
        next_value = dqn.max_q(dqn.dense_layers(target_params), boot_obs, self.activation)
        return rows[:, 0] + rows[:, 1] * next_value


@dataclasses.dataclass(frozen=True)
class BatchDoubleTarget(BatchTarget):
    """Double DQN with the target net evaluated on each sampled batch."""

    def target(self, rows, extra, reader: Reader, index, theta_layers, target_params):
        boot_obs = reader.rows(extra["boot"][index])
        q_next = dqn.q_values(dqn.dense_layers(target_params), boot_obs, self.activation)
        return dqn.double_target(theta_layers, rows[:, 0], rows[:, 1], q_next, boot_obs, self.activation)


def choose(cfg: dqn.DQNConfig, obs_size: int, replay_rows: int, sampled_rows: int,
           precompute: bool | None = None, pack_obs: bool | None = None):
    """The (observation source, target source) for this learner; ``None`` picks by size."""
    if pack_obs is None:
        pack_obs = obs_size <= PACK_OBS_MAX
    if precompute is None:
        precompute = replay_rows <= PRECOMPUTE_MAX_RATIO * sampled_rows
    obs_source = PackedObs(obs_size) if pack_obs else ReplayObs()
    kinds = {(True, False): PrecomputedTarget, (True, True): PrecomputedDoubleTarget,
             (False, False): BatchTarget, (False, True): BatchDoubleTarget}
    return obs_source, kinds[(bool(precompute), bool(cfg.double))](cfg.activation)


@dataclasses.dataclass(frozen=True)
class Update:
    """``tables(buf, target_params, window_values)`` once per episode, then ``step(...)`` per update."""

    obs_source: object
    target_source: object
    flat: dqn.FlatParams
    optimizer: object
    config: dqn.DQNConfig
    view: object = StoredView()

    def tables(self, buf: replay.EpisodeReplay, target_params, window_values=None):
        """``window_values``: the run's ``(delay, values)`` of its command window (:class:`WindowView`)."""
        reader = Reader(self.view, buf, window_values)
        columns, extra = self.target_source.tables(reader, target_params)
        columns = self.obs_source.columns(reader) + _columns(buf, buf.actions) + columns
        return {"rows": jnp.concatenate(columns, axis=1), "window_values": window_values, **extra}

    def step(self, theta, opt_state, tables, buf, target_params, index):
        """One gradient step on the flat transitions ``index`` (see replay.draw_transitions).
        Returns ``(theta, opt_state, loss, mean Q of the taken actions)``."""
        reader = Reader(self.view, buf, tables["window_values"])
        obs, rows = self.obs_source.split(tables["rows"][index], reader, index)
        actions = rows[:, 0].astype(jnp.int32)
        target = self.target_source.target(rows[:, 1:], tables, reader, index, self.flat.layers(theta), target_params)
        return dqn.flat_update(theta, opt_state, self.flat, obs, actions, target, self.optimizer, self.config)

    def apply(self, learner: dqn.LearnerState, buf: replay.EpisodeReplay, index, window_values=None):
        """:meth:`step` on a :class:`LearnerState` (params as trees): one update, for callers
        outside the training loop. Returns ``(learner, loss, mean Q)``."""
        flat = self.flat
        theta, opt_state, loss, q = self.step(flat.pack(learner.params), flat.pack_state(learner.opt_state),
                                              self.tables(buf, learner.target_params, window_values), buf,
                                              learner.target_params, index)
        learner = learner.replace(params=flat.unpack(theta, learner.params),
                                  opt_state=flat.unpack_state(opt_state, learner.opt_state))
        return learner, loss, q
