"""DQN under the learner contract (:mod:`jaxrl_delay.learn.contract`).

Epsilon-greedy over ``n_actions`` discrete actions; the update is
:class:`jaxrl_delay.learn.dqn_update.Update` (its target source and observation source chosen by
size when the learner is built, :func:`make_update`). Inside a slot the online parameters and the
optimiser state are flat vectors (``live``); the target network syncs every
``target_period_episodes`` slots.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from . import contract, dqn, replay
from .dqn_update import StoredView, Update, WindowView, choose


@dataclasses.dataclass(frozen=True)
class DQNLearner:
    config: dqn.DQNConfig
    n_actions: int
    update_rule: Update
    idle_action: int | None = None  # the env's action that applies no control (what abstain picks instead)

    @property
    def network(self) -> dqn.QNetwork:
        return dqn.QNetwork(self.config.hidden, self.n_actions, self.config.activation)

    def init_params(self, key, obs_size: int):
        return self.network.init(key, jnp.zeros((obs_size,), jnp.float32))

    def init(self, key, obs_size: int) -> dqn.LearnerState:
        params = self.init_params(key, obs_size)
        return dqn.LearnerState(params=params, target_params=params,
                                opt_state=self.update_rule.optimizer.init(params))

    def explore_inputs(self, key_of, slot, n_slots: int, shape: tuple):
        uniform = jax.random.uniform(key_of(contract.EXPLORE_UNIFORM), shape)
        random_actions = jax.random.randint(key_of(contract.EXPLORE_ACTION), shape, 0, self.n_actions)
        return uniform, random_actions

    def schedule(self, slot, n_slots: int) -> dict:
        return {"epsilon": dqn.epsilon(self.config, slot, n_slots)}

    def act(self, live, obs, explore, schedule: dict):
        theta, _ = live
        uniform, random_action = explore
        q = dqn.q_values(self.update_rule.flat.layers(theta), obs, self.config.activation, last_transposed=True)
        return dqn.epsilon_greedy(q, schedule["epsilon"], uniform, random_action)

    def begin(self, state: dqn.LearnerState, buf, window_values, run, learn: bool):
        flat = self.update_rule.flat
        live = (flat.pack(state.params), flat.pack_state(state.opt_state))
        if not learn:
            return live, None
        return live, (self.update_rule.tables(buf, state.target_params, window_values), state.target_params)

    def update(self, live, tables, buf, index, key, number):
        theta, opt_state = live
        slot_tables, target_params = tables
        theta, opt_state, loss, q = self.update_rule.step(theta, opt_state, slot_tables, buf, target_params, index)
        return (theta, opt_state), loss, q

    def end(self, state: dqn.LearnerState, live, slot) -> dqn.LearnerState:
        theta, opt_state = live
        flat = self.update_rule.flat
        state = state.replace(params=flat.unpack(theta, state.params),
                              opt_state=flat.unpack_state(opt_state, state.opt_state))
        sync = (slot + 1) % self.config.target_period_episodes == 0
        return state.replace(target_params=jax.lax.cond(sync, lambda: state.params, lambda: state.target_params))

    def greedy(self, params, obs):
        return jnp.argmax(self.network.apply(params, obs), axis=-1)

    def abstain(self, params, obs, margin):
        """argmax Q, or the idle action where acting gains at most ``margin * |Q(idle)|``
        (:func:`jaxrl_delay.learn.dqn.abstaining_greedy`)."""
        if self.idle_action is None:
            raise ValueError("abstain.margins: DQN abstains by taking the env's idle action, and the env "
                             "names none (an `idle_action` property: the action that applies no control)")
        return dqn.abstaining_greedy(self.network.apply(params, obs), margin, self.idle_action)


def make_update(spec, precompute: bool | None = None, pack_obs: bool | None = None) -> Update:
    """DQN's update for a :class:`jaxrl_delay.learn.trainer.TrainSpec`; ``None`` lets the sizes
    choose (see :func:`jaxrl_delay.learn.dqn_update.choose`)."""
    cfg, steps = spec.agent, spec.slot_steps
    sampled = (steps // cfg.train_every) * cfg.updates_per_step * cfg.batch_size
    rows = replay.slot_rows(steps, spec.segments)
    obs_source, target_source = choose(cfg, spec.stored_obs_size, spec.capacity_episodes * rows,
                                       sampled, precompute=precompute, pack_obs=pack_obs)
    network = dqn.QNetwork(cfg.hidden, spec.env.n_actions, cfg.activation)
    params_shape = jax.eval_shape(network.init, jax.random.PRNGKey(0),
                                  jnp.zeros((spec.env.observation_size,), jnp.float32))
    window = spec.command_window
    view = StoredView() if window is None else WindowView(window)
    return Update(obs_source, target_source, dqn.FlatParams.of(params_shape), dqn.make_optimizer(cfg), cfg, view)


def make(config: dqn.DQNConfig, spec) -> DQNLearner:
    """The registry's maker: DQN for the spec's discrete env."""
    idle = getattr(spec.env, "idle_action", None)
    return DQNLearner(config, int(spec.env.n_actions), make_update(spec), None if idle is None else int(idle))
