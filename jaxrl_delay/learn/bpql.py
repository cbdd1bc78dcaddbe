"""BPQL (Kim, Kim, Kang and Yang, "Belief projection-based reinforcement learning for environments
with delayed feedback", NeurIPS 2023) on SAC, under the learner contract.

Under an action delay ``d`` the augmented state ``x_t = (s_t, a_(t-d), ..., a_(t-1))`` is Markov,
but a critic on it must learn over ``d`` extra action inputs. BPQL's critic ("beta" critic) learns
on the delay-free state that a simulation has: ``Q_beta(s_(t+d), a_t)``, the state at which the
action chosen at t takes effect. The actor acts on the augmented state, and is trained to maximise
``Q_beta(s_(t+d), a) - alpha log pi(a | x_t)``. The critic's target is the delay-shifted n-step target
(``methods=delay_shifted``; ``target.n_step=1`` is the paper's) with the soft value

    V = min_i Q_beta_target_i(s_(t+d+n), a') - alpha log pi(a' | x_(t+n)),   a' ~ pi(. | x_(t+n))

since the action that acts at t+d+n is the one chosen at t+n. The env provides the split
(:class:`jaxrl_delay.envs.contract.HasDelayFreeState`: the observation's leading ``delay_free_size``
entries are ``s``, the rest the actions in flight; ``agent.observe=pending``).

Every index comes from what the replay stores: for a sampled step t the bootstrap row of an uncut
window is at time ``t + k`` (``k = d + n``, the target's bootstrap offset); ``s_(t+d)`` is the state
acted on at ``t + d`` and ``x_(t+n)`` the row ``d`` before the bootstrap row. A step whose window an
episode's end or the slot's end cuts has no ``s_(t+d)`` (its action never acted) and is left out of
the losses.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax
import jax.numpy as jnp

from . import replay
from .actor_critic import ActorCriticState, gradient_step, squashed_sample
from .sac import SACConfig, SACLearner


@dataclasses.dataclass(frozen=True)
class BPQLConfig(SACConfig):
    """BPQL's hyperparameters are SAC's (the paper builds on SAC)."""


@dataclasses.dataclass(frozen=True)
class BPQLLearner(SACLearner):
    config: BPQLConfig
    action_dim: int
    delay_free_size: int = 0  # leading observation entries that hold the delay-free state
    delay_of: Callable = None  # the env's ``delay_of(params)``: the run's delay in env steps

    def critic_input(self, obs):
        """The beta critic sees the observation's delay-free state only."""
        return obs[..., :self.delay_free_size]

    def begin(self, state, buf, window_values, run, learn: bool):
        return state, (self.delay_of(run.env), run.target.bootstrap_offset)

    def rows(self, buf: replay.EpisodeReplay, index, delay, offset):
        """``(x_t, s_(t+d), s_(t+d+n), x_(t+n), valid)`` of the sampled steps (see the module docstring)."""
        steps, slot_rows = buf.actions.shape[1], buf.obs.shape[1]
        t = index % steps
        uncut_boot = t + offset + (steps - 1 if slot_rows == 2 * steps else 0)  # a segment's next-obs half
        boot_rows = replay.bootstrap_rows(buf, index)
        valid = (buf.bootstrap_index.reshape(-1)[index] == uncut_boot) & (t + delay < steps) & (offset > delay)
        obs = replay.flat_obs(buf)
        acted = obs[replay.obs_index(buf, jnp.where(valid, index + delay, index))]
        return (obs[replay.obs_index(buf, index)], self.critic_input(acted), self.critic_input(obs[boot_rows]),
                obs[jnp.where(valid, boot_rows - delay, boot_rows)], valid)

    def update(self, live: ActorCriticState, tables, buf, index, key, number):
        delay, offset = tables
        x_now, s_acted, s_boot, x_boot, valid = self.rows(buf, index, delay, offset)
        mask = valid.astype(jnp.float32)
        mean_of = lambda v: jnp.sum(mask * v) / jnp.maximum(jnp.sum(mask), 1.0)  # noqa: E731
        actions = buf.actions.reshape((-1, self.action_dim))[index]
        partial, weight = buf.partial_return.reshape(-1)[index], buf.bootstrap_weight.reshape(-1)[index]
        params, opt_state = live.params, live.opt_state
        target_key, actor_key = jax.random.split(key)
        alpha = jnp.exp(params["log_temperature"])

        next_action, next_log_prob = squashed_sample(*self.actor.apply(params["actor"], x_boot),
                                                     jax.random.normal(target_key, actions.shape))
        q1t, q2t = self.critic.apply(live.target_params["critic"], s_boot, next_action)
        target = jax.lax.stop_gradient(partial + weight * (jnp.minimum(q1t, q2t) - alpha * next_log_prob))

        def critic_loss(critic):
            q1, q2 = self.critic.apply(critic, s_acted, actions)
            return mean_of((q1 - target) ** 2) + mean_of((q2 - target) ** 2), mean_of(q1)

        critic, critic_opt, loss, q = gradient_step(critic_loss, params["critic"], opt_state["critic"],
                                                    self.optimizer)
        live = self.actor_and_temperature_step(live, critic, critic_opt, x_now, s_acted, actor_key, mean=mean_of)
        return live, loss, q
