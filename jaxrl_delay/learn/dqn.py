"""DQN pieces as pure functions: Q-network, epsilon-greedy acting, loss and update.

The method (one-step, n-step, delay-shifted, filtered) never appears here: a sampled batch
already carries each transition's partial return and bootstrap weight (see
:mod:`jaxrl_delay.learn.targets` and :mod:`jaxrl_delay.learn.replay`), so every method runs through
the same loss.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Mapping, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import struct


@dataclasses.dataclass(frozen=True)
class DQNConfig:
    """Learner hyperparameters.

    hidden: hidden layer widths (paper: 2 x 40). learning_rate, optimizer ("adam", "sgd",
    "rmsprop"): the paper's "learning rate 0.99" cannot be a gradient step size and is read
    as the discount; ``gamma`` is 0.99. loss: "huber" or "squared". double: double DQN.
    batch_size (paper: 50). train_every: env steps between training rounds;
    updates_per_step: gradient updates per training round (per ``train_every`` env steps, not per
    env step). target_period_episodes: target-network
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
        check_learner_fields(self)
        if self.optimizer not in ("adam", "sgd", "rmsprop"):
            refuse("optimizer", self.optimizer, "must be adam, sgd or rmsprop")
        if self.loss not in ("huber", "squared"):
            refuse("loss", self.loss, "must be 'huber' or 'squared'")
        if self.target_period_episodes < 1:
            refuse("target_period_episodes", self.target_period_episodes, "must be at least 1")
        if self.learning_starts_episodes < 1:
            refuse("learning_starts_episodes", self.learning_starts_episodes,
                   "must be at least 1 (targets exist only for finished episodes)")
        for field in ("epsilon_start", "epsilon_end"):
            if not 0 <= getattr(self, field) <= 1:
                refuse(field, getattr(self, field), "must be in [0, 1]")
        if not 0 < self.epsilon_decay_fraction <= 1:
            refuse("epsilon_decay_fraction", self.epsilon_decay_fraction, "must be in (0, 1]")
        if not (math.isfinite(self.max_grad_norm) and self.max_grad_norm > 0):
            refuse("max_grad_norm", self.max_grad_norm, "must be positive")


ACTIVATIONS = {"relu": nn.relu, "tanh": nn.tanh, "elu": nn.elu}


def refuse(field: str, value, why: str):
    """Raise the error of a bad agent config value, naming the key and the value."""
    raise ValueError(f"agent.{field}: {why}, got {value!r}")


def check_learner_fields(config) -> None:
    """Refuse impossible values of the fields every learner's config has (the network, the step
    size, the discount and the loop the trainer reads), naming the field."""
    if not config.hidden or any(int(h) != h or h < 1 for h in config.hidden):
        refuse("hidden", config.hidden, "needs positive whole layer widths")
    if config.activation not in ACTIVATIONS:
        refuse("activation", config.activation, f"must be one of {sorted(ACTIVATIONS)}")
    if not (math.isfinite(config.learning_rate) and config.learning_rate > 0):
        refuse("learning_rate", config.learning_rate, "must be positive")
    if not 0 <= config.gamma <= 1:
        refuse("gamma", config.gamma, "must be in [0, 1]")
    for field in ("batch_size", "train_every", "buffer_transitions"):
        if getattr(config, field) < 1:
            refuse(field, getattr(config, field), "must be at least 1")
    if config.updates_per_step < 0:
        refuse("updates_per_step", config.updates_per_step, "must be non-negative")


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


def abstaining_greedy(q_values, margin, default_action):
    """argmax Q, unless its advantage over ``default_action`` (the zero force) is at most
    ``margin * |Q(default)|``: then the default. ``margin`` 0 is greedy (ties go to the
    default), ``inf`` never acts.

    The margin is relative to ``|Q(default)|`` so that one grid of margins fits every target:
    one-step values are sums of about 1 / (1 - gamma) rewards, sum-scaled targets are averages.
    """
    best = jnp.argmax(q_values, axis=-1)
    q_default = q_values[..., default_action]
    advantage = jnp.take_along_axis(q_values, best[..., None], axis=-1)[..., 0] - q_default
    return jnp.where(advantage > margin * jnp.abs(q_default), best, default_action)


# --------------------------------------------------------------------------
# The trainer's fast path (see jaxrl_delay.learn.trainer): the same loss and step as td_loss and
# update, arranged for XLA:CPU.
#
# * The target net's part of each target does not depend on the online parameters (except
#   through the double-DQN argmax), so the trainer computes it before the update loop.
# * The last layer is evaluated for the taken action only: each sample meets its action's
#   row of the transposed last kernel (a gather) instead of a (batch, hidden) x (hidden,
#   actions) matmul; its gradient is a scatter-add into those rows.
# * Inside the loop the online parameters and the optimiser's moments are flat vectors
#   (:class:`FlatParams`), so clipping and the optimiser are one elementwise pass each
#   instead of one per array.
# --------------------------------------------------------------------------


def dense_layers(params) -> list:
    """``[(kernel, bias), ...]`` of a :class:`QNetwork`'s params, from input to output."""
    layers = params["params"]
    return [(layers[name]["kernel"], layers[name]["bias"]) for name in _layer_names(params)]


def _layer_names(params):
    return sorted(params["params"], key=lambda name: int(name.rsplit("_", 1)[1]))


def _hidden(layers, obs, activation: str):
    act = ACTIVATIONS[activation]
    x = obs
    for kernel, bias in layers[:-1]:
        x = act(x @ kernel + bias)
    return x


def q_values(layers, obs, activation: str, last_transposed: bool = False):
    """All actions' Q-values, as ``QNetwork.apply`` computes them (layers from :func:`dense_layers`,
    or from :meth:`FlatParams.layers` with ``last_transposed``)."""
    kernel, bias = layers[-1]
    h = _hidden(layers, obs, activation)
    return (h @ kernel.T if last_transposed else h @ kernel) + bias


def max_q(layers, obs, activation: str):
    """``max_a Q(obs, a)`` for a large batch of observations (the trainer's target table).

    The max over actions is written as an elementwise maximum of the action columns, not a
    reduce: with a reduce at its root, XLA:CPU (jaxlib 0.10) hands the whole MLP to one YNNPACK
    fusion, which ran the table about twice as slowly as separate matmuls (measured on 2 vCPUs).
    """
    q = q_values(layers, obs, activation)
    return functools.reduce(jnp.maximum, [q[..., k] for k in range(q.shape[-1])])


@dataclasses.dataclass(frozen=True)
class FlatParams:
    """A QNetwork's params (or a tree shaped like them) as one vector, and back.

    Layer by layer: the kernel (row-major), then the bias; the LAST kernel is stored
    transposed, (actions, hidden), so that the rows the taken actions select are contiguous.
    """

    names: tuple
    shapes: tuple  # ((kernel shape, bias shape), ...) as in the params

    @classmethod
    def of(cls, params) -> "FlatParams":
        names = tuple(_layer_names(params))
        layers = params["params"]
        return cls(names, tuple((tuple(layers[n]["kernel"].shape), tuple(layers[n]["bias"].shape)) for n in names))

    def _pieces(self, tree):
        out = []
        for i, name in enumerate(self.names):
            kernel, bias = tree["params"][name]["kernel"], tree["params"][name]["bias"]
            out += [(kernel.T if i == len(self.names) - 1 else kernel).reshape(-1), bias.reshape(-1)]
        return out

    def pack(self, tree):
        return jnp.concatenate(self._pieces(tree))

    @staticmethod
    def concat(layers):
        """Inverse of :meth:`layers`: ``[(kernel, bias), ...]`` (last kernel transposed) as one vector."""
        return jnp.concatenate([x.reshape(-1) for layer in layers for x in layer])

    def layers(self, flat):
        """``[(kernel, bias), ..., (last kernel transposed, bias)]`` as views of ``flat``."""
        out, offset = [], 0
        for i, (k_shape, b_shape) in enumerate(self.shapes):
            if i == len(self.shapes) - 1:
                k_shape = k_shape[::-1]
            k_size, b_size = math.prod(k_shape), math.prod(b_shape)
            kernel = flat[offset:offset + k_size].reshape(k_shape)
            bias = flat[offset + k_size:offset + k_size + b_size].reshape(b_shape)
            out.append((kernel, bias))
            offset += k_size + b_size
        return out

    def unpack(self, flat, like):
        """The tree ``like`` (params, or a params-shaped tree) with its arrays taken from ``flat``."""
        layers = self.layers(flat)
        kernel, bias = layers[-1]
        layers[-1] = (kernel.T, bias)
        by_name = dict(zip(self.names, layers))

        def leaf(path, _):
            name, part = path[-2].key, path[-1].key
            return by_name[name][0 if part == "kernel" else 1]

        return jax.tree_util.tree_map_with_path(leaf, like)

    def _is_tree(self, x):
        return (
            isinstance(x, Mapping)
            and set(x) == {"params"}
            and isinstance(x["params"], Mapping)
            and tuple(sorted(x["params"])) == tuple(sorted(self.names))
        )

    def pack_state(self, opt_state):
        """Every params-shaped subtree of an optimiser state (Adam's moments, ...) as a vector."""
        return jax.tree.map(lambda x: self.pack(x) if self._is_tree(x) else x, opt_state, is_leaf=self._is_tree)

    def unpack_state(self, flat_state, like):
        """Inverse of :meth:`pack_state`; ``like`` is a state of the original structure."""
        return jax.tree.map(
            lambda ref, x: self.unpack(x, ref) if self._is_tree(ref) else x, like, flat_state, is_leaf=self._is_tree
        )


def _element_loss(error, config: DQNConfig):
    if config.loss == "huber":
        return optax.huber_loss(error, delta=config.huber_delta)
    return 0.5 * error**2


def q_taken(layers, obs, actions, activation: str):
    """Q(s, a) for the given actions only; ``layers`` from :meth:`FlatParams.layers`."""
    kernel_t, bias = layers[-1]
    h = _hidden(layers, obs, activation)
    return jnp.sum(h * kernel_t[actions], axis=-1) + bias[actions]


def flat_update(theta, opt_state, flat: FlatParams, obs, actions, target, optimizer, config: DQNConfig):
    """One gradient step on ``mean loss(Q(obs, actions) - target)`` with a precomputed target.

    The same step as :func:`update` (which computes the target from the batch itself), on the
    flat parameters ``theta`` and the flat optimiser state (:meth:`FlatParams.pack_state`).
    Returns ``(theta, opt_state, loss, mean Q of the taken actions)``.
    """

    def loss_fn(layers):
        q = q_taken(layers, obs, actions, config.activation)
        return jnp.mean(_element_loss(q - target, config)), jnp.mean(q)

    # Differentiate with respect to the layers (views of theta) and concatenate their
    # gradients: differentiating through the slicing instead would assemble the flat
    # gradient from padded copies.
    (loss, q_mean), grads = jax.value_and_grad(loss_fn, has_aux=True)(flat.layers(theta))
    grads = flat.concat(grads)
    updates, opt_state = optimizer.update(grads, opt_state, theta)
    return optax.apply_updates(theta, updates), opt_state, loss, q_mean


def double_target(online_layers, partial_return, bootstrap_weight, q_target_next, bootstrap_obs, activation: str):
    """Double-DQN target from the target net's Q-values at the bootstrap states (computed earlier);
    ``online_layers`` from :meth:`FlatParams.layers`."""
    best = jnp.argmax(q_values(online_layers, bootstrap_obs, activation, last_transposed=True), axis=-1)
    next_value = jnp.take_along_axis(q_target_next, best[:, None], axis=-1)[:, 0]
    return jax.lax.stop_gradient(partial_return + bootstrap_weight * next_value)
