"""DQN pieces as pure functions: Q-network, epsilon-greedy acting, loss and update.

The method (one-step, n-step, delay-shifted, filtered) never appears here: a sampled batch
already carries each transition's partial return and bootstrap weight (see
:mod:`jaxrl_delay.targets` and :mod:`jaxrl_delay.replay`), so every method runs through
the same loss.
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

from .replay import Batch


@dataclasses.dataclass(frozen=True)
class DQNConfig:
    """Learner hyperparameters.

    hidden: hidden layer widths (paper: 2 x 40). learning_rate, optimizer ("adam", "sgd",
    "rmsprop"): the paper's "learning rate 0.99" cannot be a gradient step size and is read
    as the discount; ``gamma`` is 0.99. loss: "huber" or "squared". double: double DQN.
    batch_size (paper: 50). train_every: env steps between training rounds;
    updates_per_step: gradient updates per round. target_period_episodes: target-network
    sync period (paper: every 50 episodes). epsilon decays linearly from epsilon_start to
    epsilon_end over the first epsilon_decay_fraction of the episodes. learning_starts_episodes:
    episodes collected before the first update (whole episodes: targets are computed when an
    episode ends). buffer_transitions: replay size (paper: 60000). max_grad_norm: clipping.
    """

    hidden: tuple[int, ...] = (40, 40)
    activation: str = "relu"
    learning_rate: float = 1e-3
    optimizer: str = "adam"
    loss: str = "huber"
    huber_delta: float = 1.0
    double: bool = False
    gamma: float = 0.99
    batch_size: int = 50
    train_every: int = 4
    updates_per_step: int = 1
    target_period_episodes: int = 1
    epsilon_start: float = 1.0
    epsilon_end: float = 0.1
    epsilon_decay_fraction: float = 0.5
    learning_starts_episodes: int = 1
    buffer_transitions: int = 60000
    max_grad_norm: float = 10.0

    def __post_init__(self):
        def bad(field, value, why):
            raise ValueError(f"agent.{field}: {why}, got {value!r}")

        if not self.hidden or any(int(h) != h or h < 1 for h in self.hidden):
            bad("hidden", self.hidden, "needs positive whole layer widths")
        if self.activation not in ACTIVATIONS:
            bad("activation", self.activation, f"must be one of {sorted(ACTIVATIONS)}")
        if not (math.isfinite(self.learning_rate) and self.learning_rate > 0):
            bad("learning_rate", self.learning_rate, "must be positive")
        if self.optimizer not in ("adam", "sgd", "rmsprop"):
            bad("optimizer", self.optimizer, "must be adam, sgd or rmsprop")
        if self.loss not in ("huber", "squared"):
            bad("loss", self.loss, "must be 'huber' or 'squared'")
        if not 0 <= self.gamma <= 1:
            bad("gamma", self.gamma, "must be in [0, 1]")
        for field in ("batch_size", "train_every", "target_period_episodes", "buffer_transitions"):
            if getattr(self, field) < 1:
                bad(field, getattr(self, field), "must be at least 1")
        if self.updates_per_step < 0:
            bad("updates_per_step", self.updates_per_step, "must be non-negative")
        if self.learning_starts_episodes < 1:
            bad("learning_starts_episodes", self.learning_starts_episodes,
                "must be at least 1 (targets exist only for finished episodes)")
        for field in ("epsilon_start", "epsilon_end"):
            if not 0 <= getattr(self, field) <= 1:
                bad(field, getattr(self, field), "must be in [0, 1]")
        if not 0 < self.epsilon_decay_fraction <= 1:
            bad("epsilon_decay_fraction", self.epsilon_decay_fraction, "must be in (0, 1]")
        if not (math.isfinite(self.max_grad_norm) and self.max_grad_norm > 0):
            bad("max_grad_norm", self.max_grad_norm, "must be positive")


ACTIVATIONS = {"relu": nn.relu, "tanh": nn.tanh, "elu": nn.elu}


class QNetwork(nn.Module):
    """MLP from an observation to one Q-value per action."""

    hidden: Sequence[int]
    n_actions: int
    activation: str = "relu"

    @nn.compact
    def __call__(self, obs):
        act = ACTIVATIONS[self.activation]
        x = obs
        for width in self.hidden:
            x = act(nn.Dense(width)(x))
        return nn.Dense(self.n_actions)(x)


@struct.dataclass
class LearnerState:
    params: dict
    target_params: dict
    opt_state: optax.OptState


def make_optimizer(config: DQNConfig) -> optax.GradientTransformation:
    base = {"adam": optax.adam, "sgd": optax.sgd, "rmsprop": optax.rmsprop}[config.optimizer]
    return optax.chain(optax.clip_by_global_norm(config.max_grad_norm), base(config.learning_rate))


def epsilon(config: DQNConfig, episode, n_episodes: int):
    """Linear decay over the first epsilon_decay_fraction of training, per episode."""
    decay_episodes = max(1.0, config.epsilon_decay_fraction * n_episodes)
    frac = jnp.clip(episode / decay_episodes, 0.0, 1.0)
    return config.epsilon_start + frac * (config.epsilon_end - config.epsilon_start)


def epsilon_greedy(q_values, eps, uniform, random_action):
    """Pick argmax Q with probability 1 - eps, else the pre-drawn random action."""
    return jnp.where(uniform < eps, random_action, jnp.argmax(q_values, axis=-1))


def td_loss(params, target_params, batch: Batch, network: QNetwork, config: DQNConfig):
    q = network.apply(params, batch.obs)
    q_taken = jnp.take_along_axis(q, batch.actions[:, None], axis=-1)[:, 0]
    q_next_target = network.apply(target_params, batch.bootstrap_obs)
    if config.double:
        best = jnp.argmax(network.apply(params, batch.bootstrap_obs), axis=-1)
        next_value = jnp.take_along_axis(q_next_target, best[:, None], axis=-1)[:, 0]
    else:
        next_value = jnp.max(q_next_target, axis=-1)
    target = jax.lax.stop_gradient(batch.partial_return + batch.bootstrap_weight * next_value)
    error = q_taken - target
    if config.loss == "huber":
        loss = optax.huber_loss(error, delta=config.huber_delta)
    else:
        loss = 0.5 * error**2
    return jnp.mean(loss), jnp.mean(q_taken)


def update(state: LearnerState, batch: Batch, network: QNetwork, optimizer, config: DQNConfig):
    """One gradient step. Returns (state, loss, mean Q of the taken actions)."""
    (loss, q_mean), grads = jax.value_and_grad(td_loss, has_aux=True)(
        state.params, state.target_params, batch, network, config
    )
    updates, opt_state = optimizer.update(grads, state.opt_state, state.params)
    params = optax.apply_updates(state.params, updates)
    return state.replace(params=params, opt_state=opt_state), loss, q_mean
