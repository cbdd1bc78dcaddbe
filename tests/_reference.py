"""Plain reference implementations the tests check the package against (never used by it).

* :func:`td_loss` / :func:`update`: the textbook DQN step on a sampled :class:`Batch`, with the
  target computed from the batch itself through ``QNetwork.apply`` (no flat parameters, no
  precomputed tables, no last-layer gather).
* :func:`batch_at` / :func:`sample`: the :class:`Batch` of the replay's flat transition indices,
  gathered with plain (episode, step) indexing.
* :func:`episode_targets_direct`: :func:`jaxrl_delay.learn.targets.episode_targets` with a dense
  (T, L_MAX) gather and sum instead of the FFT, to check the FFT path against (small L_MAX only).
* :func:`compute_target`: the TD target ``partial_return + bootstrap_weight * next_q_max``.
* :func:`peak_reductions`: ``1 - peak / uncontrolled peak`` of an LQR rollout
  (:func:`jaxrl_delay.baselines.lqg.lqr_policy_rollout`), the figure the LQR tests bound.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from jaxrl_delay.envs.structural import EnvParams
from jaxrl_delay.learn import replay as R
from jaxrl_delay.learn.targets import TargetSpec, _bootstrap, _window_sums


@struct.dataclass
class Batch:
    obs: jnp.ndarray
    actions: jnp.ndarray
    partial_return: jnp.ndarray
    bootstrap_weight: jnp.ndarray
    bootstrap_obs: jnp.ndarray


def batch_at(buf: R.EpisodeReplay, index) -> Batch:
    """The transitions ``index`` (flat, ``e * T + t``) with their stored bootstrap observations."""
    steps = buf.actions.shape[1]
    e, t = index // steps, index % steps
    return Batch(
        obs=buf.obs[e, t],
        actions=buf.actions[e, t],
        partial_return=buf.partial_return[e, t],
        bootstrap_weight=buf.bootstrap_weight[e, t],
        bootstrap_obs=buf.obs[e, buf.bootstrap_index[e, t]],
    )


def sample(buf: R.EpisodeReplay, key, batch_size: int) -> Batch:
    """A batch drawn the way the trainer draws its samples (:func:`replay.draw_transitions`)."""
    return batch_at(buf, R.draw_transitions(buf, key, (batch_size,)))


def td_loss(params, target_params, batch: Batch, network, config):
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


def update(state, batch: Batch, network, optimizer, config):
    """One gradient step. Returns (state, loss, mean Q of the taken actions)."""
    (loss, q_mean), grads = jax.value_and_grad(td_loss, has_aux=True)(
        state.params, state.target_params, batch, network, config
    )
    updates, opt_state = optimizer.update(grads, state.opt_state, state.params)
    params = optax.apply_updates(state.params, updates)
    return state.replace(params=params, opt_state=opt_state), loss, q_mean


def episode_targets_direct(rewards, spec: TargetSpec, terminated):
    """Same as :func:`jaxrl_delay.learn.targets.episode_targets` with a dense (T, L_MAX) gather
    and sum; for small L_MAX. Shares the episode-end rule (``_bootstrap``, ``_window_sums``) with
    the package, so a mismatch points at the FFT correlation."""
    rewards = jnp.asarray(rewards, dtype=jnp.float32)
    T = rewards.shape[0]
    w = spec.reward_weights.astype(jnp.float32)
    l_max = w.shape[-1]
    mean = jnp.mean(rewards)
    padded = jnp.concatenate([rewards - mean, jnp.zeros((l_max,), jnp.float32)])
    windows = padded[jnp.arange(T)[:, None] + jnp.arange(l_max)[None, :]]  # (T, L_MAX)
    index, weight, m = _bootstrap(spec, T, terminated, None)
    partial = jnp.dot(windows, w, precision=jax.lax.Precision.HIGHEST) + mean * _window_sums(spec, m)
    return partial, index, weight


def compute_target(partial_return, bootstrap_weight, next_q_max):
    """``partial_return + bootstrap_weight * next_q_max`` (broadcasting)."""
    return partial_return + bootstrap_weight * next_q_max


def peak_reductions(histories: dict, params: EnvParams) -> dict:
    """1 - peak / uncontrolled peak for the monitored floor's u, v and the env's acceleration.

    The uncontrolled peaks are ``params.response_max`` (the reward normalisers), computed at the
    same control steps and with the same acceleration kind. Unbatched params and histories only.
    """
    rows = {2: "relative_acceleration", 3: "absolute_acceleration"}
    m = params.monitored
    ref = np.asarray(params.response_max, dtype=np.float64)
    keys = ("displacement", "velocity", rows[params.acceleration_row])
    out = {}
    for name, key, r in zip(("displacement", "velocity", "acceleration"), keys, ref):
        out[name] = 1.0 - float(np.abs(np.asarray(histories[key])[:, m]).max()) / float(r)
    out["force"] = float(np.abs(np.asarray(histories["force_applied"])).max())
    return out
