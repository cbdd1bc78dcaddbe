"""What TD3 and SAC share: their config, networks, state, replay batch and target-network averaging.

Actions are vectors in [-1, 1]^action_dim (the env maps them to its own range; see
:mod:`jaxrl_delay.envs.contract`). A batch is read from the episode replay exactly as DQN's is:
each sampled transition carries its target's reward part and bootstrap weight, so a continuous
learner's target is ``partial_return + bootstrap_weight * V(s_boot)`` with its own ``V``, for
every method.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import struct

from . import replay
from . import contract
from .dqn import ACTIVATIONS, check_learner_fields, refuse


@dataclasses.dataclass(frozen=True)
class ActorCriticConfig:
    """Hyperparameters TD3 and SAC share (their defaults are the papers' and SB3's, but for the
    replay size, which is in transitions and bounded by memory on a laptop).

    hidden: hidden widths of the actor and of each critic. learning_rate: Adam's, for the actor,
    the critics (and SAC's temperature). gamma: the discount of the method's targets. tau: the
    target networks' Polyak step. batch_size, train_every (env steps between training rounds),
    updates_per_step (gradient updates per training round, i.e. per ``train_every`` env steps),
    learning_starts_episodes (slots of uniform random actions before the first update),
    buffer_transitions and max_grad_norm (``inf``: no clipping) as for DQN.
    """

    hidden: tuple[int, ...] = (256, 256)
    activation: str = "relu"
    learning_rate: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005
    batch_size: int = 256
    train_every: int = 1
    updates_per_step: int = 1
    learning_starts_episodes: int = 1
    buffer_transitions: int = 100_000
    max_grad_norm: float = math.inf

    def __post_init__(self):
        check_learner_fields(self)
        if not 0 < self.tau <= 1:
            refuse("tau", self.tau, "must be in (0, 1]")
        if self.learning_starts_episodes < 1:
            refuse("learning_starts_episodes", self.learning_starts_episodes, "must be at least 1")
        if not self.max_grad_norm > 0:
            refuse("max_grad_norm", self.max_grad_norm, "must be positive (inf: no clipping)")


class MLP(nn.Module):
    hidden: Sequence[int]
    out: int
    activation: str = "relu"

    @nn.compact
    def __call__(self, x):
        act = ACTIVATIONS[self.activation]
        for width in self.hidden:
            x = act(nn.Dense(width)(x))
        return nn.Dense(self.out)(x)


class DeterministicActor(nn.Module):
    """TD3's actor: observation -> action in [-1, 1]^action_dim."""

    hidden: Sequence[int]
    action_dim: int
    activation: str = "relu"

    @nn.compact
    def __call__(self, obs):
        return jnp.tanh(MLP(self.hidden, self.action_dim, self.activation)(obs))


class GaussianActor(nn.Module):
    """SAC's actor: observation -> (mean, log std) of the Gaussian before the tanh squash."""

    hidden: Sequence[int]
    action_dim: int
    activation: str = "relu"
    log_std_min: float = -5.0
    log_std_max: float = 2.0

    @nn.compact
    def __call__(self, obs):
        out = MLP(self.hidden, 2 * self.action_dim, self.activation)(obs)
        mean, log_std = jnp.split(out, 2, axis=-1)
        # A smooth squash into [min, max], as CleanRL's SAC: a hard clip has no gradient outside it.
        log_std = self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (jnp.tanh(log_std) + 1)
        return mean, log_std


def squashed_sample(mean, log_std, noise):
    """``(a, log pi(a))`` for ``a = tanh(mean + std * noise)``; the log-density includes the tanh's
    Jacobian, ``log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u))`` (stable for large |u|)."""
    u = mean + jnp.exp(log_std) * noise
    gaussian = -0.5 * (noise**2 + jnp.log(2 * jnp.pi)) - log_std
    jacobian = 2 * (jnp.log(2.0) - u - jax.nn.softplus(-2 * u))
    return jnp.tanh(u), jnp.sum(gaussian - jacobian, axis=-1)


class TwinCritic(nn.Module):
    """Two independent Q-networks ``(obs, action) -> (q1, q2)``, as one vmapped module (one batched
    matmul per layer instead of two)."""

    hidden: Sequence[int]
    activation: str = "relu"

    @nn.compact
    def __call__(self, obs, action):
        twins = nn.vmap(MLP, variable_axes={"params": 0}, split_rngs={"params": True},
                        in_axes=None, out_axes=0, axis_size=2)
        q = twins(self.hidden, 1, self.activation)(jnp.concatenate([obs, action], axis=-1))
        return q[0, ..., 0], q[1, ..., 0]


@struct.dataclass
class ActorCriticState:
    params: dict  # {"actor", "critic"} (and SAC's "log_temperature")
    target_params: dict  # the Polyak-averaged copies the targets read
    opt_state: dict  # one optimiser state per entry of params


def make_optimizer(config: ActorCriticConfig) -> optax.GradientTransformation:
    adam = optax.adam(config.learning_rate)
    if math.isfinite(config.max_grad_norm):
        return optax.chain(optax.clip_by_global_norm(config.max_grad_norm), adam)
    return adam


def polyak(target, online, tau: float):
    return jax.tree.map(lambda t, o: (1 - tau) * t + tau * o, target, online)


@struct.dataclass
class Batch:
    obs: jnp.ndarray  # (B, obs)
    actions: jnp.ndarray  # (B, action_dim)
    partial_return: jnp.ndarray  # (B,) the target's reward part
    bootstrap_weight: jnp.ndarray  # (B,) its weight on V(s_boot)
    bootstrap_obs: jnp.ndarray  # (B, obs)


def read_batch(buf: replay.EpisodeReplay, index) -> Batch:
    """The sampled flat transitions ``index`` (:func:`replay.draw_transitions`)."""
    obs = replay.flat_obs(buf)
    actions = buf.actions.reshape((-1,) + buf.actions.shape[2:])
    return Batch(obs=obs[replay.obs_index(buf, index)], actions=actions[index],
                 partial_return=buf.partial_return.reshape(-1)[index],
                 bootstrap_weight=buf.bootstrap_weight.reshape(-1)[index],
                 bootstrap_obs=obs[replay.bootstrap_rows(buf, index)])


def gradient_step(loss_fn, params, opt_state, optimizer):
    """One optimiser step on ``loss_fn(params) -> (loss, aux)``: ``(params, opt_state, loss, aux)``."""
    (loss, aux), grads = jax.value_and_grad(loss_fn, has_aux=True)(params)
    updates, opt_state = optimizer.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state, loss, aux


def uniform_actions(key, shape, action_dim: int):
    """Uniform random actions in [-1, 1]^action_dim, leading axes ``shape`` (the warm-up's)."""
    return jax.random.uniform(key, tuple(shape) + (action_dim,), minval=-1.0, maxval=1.0)


def abstaining_action(action, q_action, q_zero, margin):
    """The greedy ``action``, unless its critic's advantage over the zero action is at most
    ``margin * |Q(zero)|``: then zero (no force). ``margin`` 0 acts wherever the critic prefers the
    action, ``inf`` never acts (as DQN's :func:`jaxrl_delay.learn.dqn.abstaining_greedy`)."""
    acts = q_action - q_zero > margin * jnp.abs(q_zero)
    return jnp.where(acts[..., None], action, jnp.zeros_like(action))  # one decision per action vector


class ActorCriticLearner:
    """What TD3's and SAC's learners share under the contract (they set ``config``, ``action_dim``,
    ``actor`` and ``greedy``): twin critics, Adam, exploration draws (acting noise and the warm-up's
    uniform actions), the warm-up schedule, a whole-state ``live``, and abstention."""

    @property
    def critic(self) -> TwinCritic:
        return TwinCritic(self.config.hidden, self.config.activation)

    @property
    def optimizer(self):
        return make_optimizer(self.config)

    def explore_inputs(self, key_of, slot, n_slots: int, shape: tuple):
        noise = jax.random.normal(key_of(contract.EXPLORE_ACTION), tuple(shape) + (self.action_dim,))
        return noise, uniform_actions(key_of(contract.EXPLORE_UNIFORM), shape, self.action_dim)

    def schedule(self, slot, n_slots: int) -> dict:
        return {"random_actions": (slot < self.config.learning_starts_episodes).astype(jnp.float32)}

    def begin(self, state, buf, window_values, run, learn: bool):
        return state, None

    def end(self, state, live, slot):
        return live

    def critic_input(self, obs):
        """What the critics see of an observation: all of it (BPQL's: its delay-free state)."""
        return obs

    def init_networks(self, key, obs_size: int) -> dict:
        """Fresh ``{"actor", "critic"}`` params for observations of ``obs_size`` entries."""
        actor_key, critic_key = jax.random.split(key)
        obs, action = jnp.zeros((obs_size,), jnp.float32), jnp.zeros((self.action_dim,), jnp.float32)
        return {"actor": self.actor.init(actor_key, obs),
                "critic": self.critic.init(critic_key, self.critic_input(obs), action)}

    def q_value(self, params, obs, action):
        """The smaller twin critic's value of ``action`` at ``obs``."""
        q1, q2 = self.critic.apply(params["critic"], self.critic_input(obs), action)
        return jnp.minimum(q1, q2)

    def abstain(self, params, obs, margin):
        """The greedy action, or zero (no force) where it gains too little (:func:`abstaining_action`)."""
        action = self.greedy(params, obs)
        return abstaining_action(action, self.q_value(params, obs, action),
                                 self.q_value(params, obs, jnp.zeros_like(action)), margin)
