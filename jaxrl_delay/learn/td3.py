"""TD3 (Fujimoto, van Hoof and Meger, ICML 2018) under the learner contract.

Twin critics, a delayed actor update (every ``policy_delay`` critic updates, with the target
networks' Polyak step), and target policy smoothing. The bootstrap value of every method's target is

    V(s) = min_i Q_target_i(s, clip(actor_target(s) + clip(eps, -c, c), -1, 1)),   eps ~ N(0, sigma^2)

and the target ``y = partial_return + bootstrap_weight * V(s_boot)`` (one-step: ``r + gamma (1 - done) V``).
Exploration adds N(0, exploration_noise^2) to the actor's action; the first
``learning_starts_episodes`` slots act uniformly at random.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from .actor_critic import (
    ActorCriticConfig,
    ActorCriticLearner,
    ActorCriticState,
    DeterministicActor,
    gradient_step,
    polyak,
    read_batch,
)
from .dqn import refuse


@dataclasses.dataclass(frozen=True)
class TD3Config(ActorCriticConfig):
    """TD3's own: policy_delay (critic updates per actor update), exploration_noise (std of the
    acting noise), target_noise and noise_clip (the target policy smoothing), all on the [-1, 1]
    action scale."""

    policy_delay: int = 2
    exploration_noise: float = 0.1
    target_noise: float = 0.2
    noise_clip: float = 0.5

    def __post_init__(self):
        super().__post_init__()
        if self.policy_delay < 1:
            refuse("policy_delay", self.policy_delay, "must be at least 1")
        for field in ("exploration_noise", "target_noise", "noise_clip"):
            if not getattr(self, field) >= 0:
                refuse(field, getattr(self, field), "must be non-negative")


@dataclasses.dataclass(frozen=True)
class TD3Learner(ActorCriticLearner):
    config: TD3Config
    action_dim: int

    @property
    def actor(self) -> DeterministicActor:
        return DeterministicActor(self.config.hidden, self.action_dim, self.config.activation)

    def init_params(self, key, obs_size: int) -> dict:
        return self.init_networks(key, obs_size)

    def init(self, key, obs_size: int) -> ActorCriticState:
        params = self.init_params(key, obs_size)
        return ActorCriticState(params=params, target_params=params,
                                opt_state={k: self.optimizer.init(v) for k, v in params.items()})

    def act(self, live: ActorCriticState, obs, explore, schedule: dict):
        noise, uniform = explore
        action = jnp.clip(self.actor.apply(live.params["actor"], obs) + self.config.exploration_noise * noise,
                          -1.0, 1.0)
        return jnp.where(schedule["random_actions"] > 0, uniform, action)

    def bootstrap_value(self, target_params, obs, key):
        """``min_i Q_target_i(obs, smoothed target action)`` (the module docstring's V)."""
        cfg = self.config
        action = self.actor.apply(target_params["actor"], obs)
        noise = jnp.clip(cfg.target_noise * jax.random.normal(key, action.shape), -cfg.noise_clip, cfg.noise_clip)
        q1, q2 = self.critic.apply(target_params["critic"], obs, jnp.clip(action + noise, -1.0, 1.0))
        return jnp.minimum(q1, q2)

    def update(self, live: ActorCriticState, tables, buf, index, key, number):
        cfg, batch = self.config, read_batch(buf, index)
        target = jax.lax.stop_gradient(
            batch.partial_return + batch.bootstrap_weight * self.bootstrap_value(live.target_params,
                                                                                 batch.bootstrap_obs, key))

        def critic_loss(params):
            q1, q2 = self.critic.apply(params, batch.obs, batch.actions)
            return jnp.mean((q1 - target) ** 2) + jnp.mean((q2 - target) ** 2), jnp.mean(q1)

        critic, critic_opt, loss, q = gradient_step(critic_loss, live.params["critic"], live.opt_state["critic"],
                                                    self.optimizer)
        live = live.replace(params={**live.params, "critic": critic},
                            opt_state={**live.opt_state, "critic": critic_opt})
        # ``number`` is unbatched (contract), so this stays a branch under vmap.
        live = jax.lax.cond(number % cfg.policy_delay == 0, lambda s: self.actor_step(s, batch.obs), lambda s: s,
                            live)
        return live, loss, q

    def actor_step(self, live: ActorCriticState, obs) -> ActorCriticState:
        """The delayed actor update (maximise Q1 at the actor's action) and the targets' Polyak step."""
        critic = live.params["critic"]

        def actor_loss(params):
            q1, _ = self.critic.apply(critic, obs, self.actor.apply(params, obs))
            return -jnp.mean(q1), None

        actor, actor_opt, _, _ = gradient_step(actor_loss, live.params["actor"], live.opt_state["actor"],
                                               self.optimizer)
        params = {**live.params, "actor": actor}
        return live.replace(params=params, opt_state={**live.opt_state, "actor": actor_opt},
                            target_params=polyak(live.target_params, params, self.config.tau))

    def greedy(self, params, obs):
        return self.actor.apply(params["actor"], obs)
