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

from .actor_critic import (
    ActorCriticConfig,
    ActorCriticLearner,
    ActorCriticState,
    GaussianActor,
    gradient_step,
    polyak,
    read_batch,
    squashed_sample,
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
class SACLearner(ActorCriticLearner):
    config: SACConfig
    action_dim: int

    @property
    def actor(self) -> GaussianActor:
        return GaussianActor(self.config.hidden, self.action_dim, self.config.activation)

    @property
    def target_entropy(self) -> float:
        target = self.config.target_entropy
        return -float(self.action_dim) if target is None else float(target)

    def init_params(self, key, obs_size: int) -> dict:
        return {**self.init_networks(key, obs_size),
                "log_temperature": jnp.log(jnp.float32(self.config.init_temperature))}

    def init(self, key, obs_size: int) -> ActorCriticState:
        params = self.init_params(key, obs_size)
        opt = self.optimizer
        return ActorCriticState(params=params, target_params={"critic": params["critic"]},
                                opt_state={"actor": opt.init(params["actor"]), "critic": opt.init(params["critic"]),
                                           "log_temperature": optax.adam(self.config.learning_rate).init(
                                               params["log_temperature"])})

    def act(self, live: ActorCriticState, obs, explore, schedule: dict):
        noise, uniform = explore
        action, _ = squashed_sample(*self.actor.apply(live.params["actor"], obs), noise)
        return jnp.where(schedule["random_actions"] > 0, uniform, action)

    def bootstrap_value(self, params, target_params, obs, key):
        """The soft value ``min_i Q_target_i(obs, a') - alpha log pi(a'|obs)`` (module docstring)."""
        mean, log_std = self.actor.apply(params["actor"], obs)
        action, log_prob = squashed_sample(mean, log_std, jax.random.normal(key, mean.shape))
        q1, q2 = self.critic.apply(target_params["critic"], obs, action)
        return jnp.minimum(q1, q2) - jnp.exp(params["log_temperature"]) * log_prob

    def update(self, live: ActorCriticState, tables, buf, index, key, number):
        batch, (target_key, actor_key) = read_batch(buf, index), jax.random.split(key)
        params, opt_state = live.params, live.opt_state
        value = self.bootstrap_value(params, live.target_params, batch.bootstrap_obs, target_key)
        target = jax.lax.stop_gradient(batch.partial_return + batch.bootstrap_weight * value)

        def critic_loss(critic):
            q1, q2 = self.critic.apply(critic, batch.obs, batch.actions)
            return jnp.mean((q1 - target) ** 2) + jnp.mean((q2 - target) ** 2), jnp.mean(q1)

        critic, critic_opt, loss, q = gradient_step(critic_loss, params["critic"], opt_state["critic"],
                                                    self.optimizer)
        live = self.actor_and_temperature_step(live, critic, critic_opt, batch.obs, batch.obs, actor_key)
        return live, loss, q

    def actor_and_temperature_step(self, live: ActorCriticState, critic, critic_opt, actor_obs, critic_obs, key,
                                   mean=jnp.mean) -> ActorCriticState:
        """After the critic's step: the actor's step on ``alpha log pi(a|actor_obs) - min Q(critic_obs, a)``
        under the new critic, the temperature's step towards the target entropy, and the critic
        targets' Polyak step. ``mean``: how a batch's losses are averaged (BPQL masks some out)."""
        params, opt_state = live.params, live.opt_state
        alpha = jnp.exp(params["log_temperature"])
        noise = jax.random.normal(key, (actor_obs.shape[0], self.action_dim))

        def actor_loss(actor):
            action, log_prob = squashed_sample(*self.actor.apply(actor, actor_obs), noise)
            q1, q2 = self.critic.apply(critic, critic_obs, action)
            return mean(alpha * log_prob - jnp.minimum(q1, q2)), log_prob

        actor, actor_opt, _, log_prob = gradient_step(actor_loss, params["actor"], opt_state["actor"],
                                                      self.optimizer)
        log_temperature, temperature_opt = params["log_temperature"], opt_state["log_temperature"]
        if self.config.learn_temperature:
            gap = jax.lax.stop_gradient(log_prob + self.target_entropy)
            log_temperature, temperature_opt, _, _ = gradient_step(
                lambda t: (-mean(t * gap), None), log_temperature, temperature_opt,
                optax.adam(self.config.learning_rate))
        return ActorCriticState(
            params={"actor": actor, "critic": critic, "log_temperature": log_temperature},
            target_params={"critic": polyak(live.target_params["critic"], critic, self.config.tau)},
            opt_state={"actor": actor_opt, "critic": critic_opt, "log_temperature": temperature_opt})

    def greedy(self, params, obs):
        mean, _ = self.actor.apply(params["actor"], obs)
        return jnp.tanh(mean)
