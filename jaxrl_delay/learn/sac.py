"""SAC (Haarnoja et al., 2018, with the learned temperature of "SAC: algorithms and applications")
under the learner contract.

A squashed Gaussian actor, twin critics with Polyak-averaged targets, and a temperature alpha
learned towards ``target_entropy`` (default ``-action_dim``). The bootstrap value of every method's
target is the soft value

    V(s) = min_i Q_target_i(s, a') - alpha * log pi(a' | s),   a' ~ pi(. | s)

so ``y = partial_return + bootstrap_weight * V(s_boot)``. For an n-step or filtered target the
entropy bonus enters through ``V`` only, not at the steps the reward part sums (the common n-step
SAC choice). Exploration samples the policy; the first ``learning_starts_episodes`` slots act
uniformly at random. The greedy action is ``tanh(mean)``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import jax
import jax.numpy as jnp
import optax

from . import contract
from .actor_critic import (
    AbstainingMixin,
    ActorCriticConfig,
    ActorCriticState,
    GaussianActor,
    TwinCritic,
    gradient_step,
    make_optimizer,
    polyak,
    read_batch,
    squashed_sample,
    uniform_actions,
)


@dataclasses.dataclass(frozen=True)
class SACConfig(ActorCriticConfig):
    """SAC's own: init_temperature (alpha at the start), learn_temperature (else alpha stays fixed),
    target_entropy (None: ``-action_dim``)."""

    init_temperature: float = 1.0
    learn_temperature: bool = True
    target_entropy: Optional[float] = None

    def __post_init__(self):
        super().__post_init__()
        if not (math.isfinite(self.init_temperature) and self.init_temperature > 0):
            raise ValueError(f"agent.init_temperature: must be positive, got {self.init_temperature!r}")


@dataclasses.dataclass(frozen=True)
class SACLearner(AbstainingMixin):
    config: SACConfig
    action_dim: int

    @property
    def actor(self) -> GaussianActor:
        return GaussianActor(self.config.hidden, self.action_dim, self.config.activation)

    @property
    def critic(self) -> TwinCritic:
        return TwinCritic(self.config.hidden, self.config.activation)

    @property
    def optimizer(self):
        return make_optimizer(self.config)

    @property
    def target_entropy(self) -> float:
        target = self.config.target_entropy
        return -float(self.action_dim) if target is None else float(target)

    def init_params(self, key, obs_size: int) -> dict:
        actor_key, critic_key = jax.random.split(key)
        obs, action = jnp.zeros((obs_size,), jnp.float32), jnp.zeros((self.action_dim,), jnp.float32)
        return {"actor": self.actor.init(actor_key, obs), "critic": self.critic.init(critic_key, obs, action),
                "log_temperature": jnp.log(jnp.float32(self.config.init_temperature))}

    def init(self, key, obs_size: int) -> ActorCriticState:
        params = self.init_params(key, obs_size)
        opt = self.optimizer
        return ActorCriticState(params=params, target_params={"critic": params["critic"]},
                                opt_state={"actor": opt.init(params["actor"]), "critic": opt.init(params["critic"]),
                                           "log_temperature": optax.adam(self.config.learning_rate).init(
                                               params["log_temperature"])})

    def explore_inputs(self, key_of, slot, n_slots: int, shape: tuple):
        noise = jax.random.normal(key_of(contract.EXPLORE_ACTION), tuple(shape) + (self.action_dim,))
        return noise, uniform_actions(key_of(contract.EXPLORE_UNIFORM), shape, self.action_dim)

    def schedule(self, slot, n_slots: int) -> dict:
        return {"random_actions": (slot < self.config.learning_starts_episodes).astype(jnp.float32)}

    def act(self, live: ActorCriticState, obs, explore, schedule: dict):
        noise, uniform = explore
        action, _ = squashed_sample(*self.actor.apply(live.params["actor"], obs), noise)
        return jnp.where(schedule["random_actions"] > 0, uniform, action)

    def begin(self, state, buf, window_values, run, learn: bool):
        return state, None

    def bootstrap_value(self, params, target_params, obs, key):
        """The soft value ``min_i Q_target_i(obs, a') - alpha log pi(a'|obs)`` (module docstring)."""
        mean, log_std = self.actor.apply(params["actor"], obs)
        action, log_prob = squashed_sample(mean, log_std, jax.random.normal(key, mean.shape))
        q1, q2 = self.critic.apply(target_params["critic"], obs, action)
        return jnp.minimum(q1, q2) - jnp.exp(params["log_temperature"]) * log_prob

    def update(self, live: ActorCriticState, tables, buf, index, key, number):
        batch, (target_key, actor_key) = read_batch(buf, index), jax.random.split(key)
        params, opt_state = live.params, live.opt_state
        target = jax.lax.stop_gradient(
            batch.partial_return
            + batch.bootstrap_weight * self.bootstrap_value(params, live.target_params, batch.bootstrap_obs, target_key))

        def critic_loss(critic):
            q1, q2 = self.critic.apply(critic, batch.obs, batch.actions)
            return jnp.mean((q1 - target) ** 2) + jnp.mean((q2 - target) ** 2), jnp.mean(q1)

        critic, critic_opt, loss, q = gradient_step(critic_loss, params["critic"], opt_state["critic"],
                                                    self.optimizer)
        alpha = jnp.exp(params["log_temperature"])
        noise = jax.random.normal(actor_key, batch.actions.shape)

        def actor_loss(actor):
            action, log_prob = squashed_sample(*self.actor.apply(actor, batch.obs), noise)
            q1, q2 = self.critic.apply(critic, batch.obs, action)
            return jnp.mean(alpha * log_prob - jnp.minimum(q1, q2)), log_prob

        actor, actor_opt, _, log_prob = gradient_step(actor_loss, params["actor"], opt_state["actor"],
                                                      self.optimizer)
        log_temperature, temperature_opt = params["log_temperature"], opt_state["log_temperature"]
        if self.config.learn_temperature:
            gap = jax.lax.stop_gradient(log_prob + self.target_entropy)
            log_temperature, temperature_opt, _, _ = gradient_step(
                lambda t: (-jnp.mean(t * gap), None), log_temperature, temperature_opt,
                optax.adam(self.config.learning_rate))
        params = {"actor": actor, "critic": critic, "log_temperature": log_temperature}
        live = ActorCriticState(
            params=params,
            target_params={"critic": polyak(live.target_params["critic"], critic, self.config.tau)},
            opt_state={"actor": actor_opt, "critic": critic_opt, "log_temperature": temperature_opt})
        return live, loss, q

    def end(self, state, live, slot):
        return live

    def greedy(self, params, obs):
        mean, _ = self.actor.apply(params["actor"], obs)
        return jnp.tanh(mean)
