"""Greedy rollouts of trained policies, the uncontrolled reference and response metrics.

Evaluation never explores: the action is the learner's greedy one (``greedy(params, obs)``: argmax Q
for DQN, the deterministic actor for TD3 and SAC). Metrics are those of structural
control: the peak and RMS of the monitored floor's displacement [m], velocity [m/s] and
acceleration [m/s^2] (absolute and relative), and the peak actuator force [N]. The
uncontrolled metrics are the reference that callers express reductions against.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..envs.structural import Env, EnvParams

RESPONSES = ("displacement", "velocity", "absolute_acceleration", "relative_acceleration")


def history_metrics(info, monitored: int) -> dict:
    """Peak and RMS of each response of the monitored floor, and the peak force.

    ``info`` holds one episode's histories, time first: (T, n_dof) responses, (T,) force.
    """
    out = {}
    for name in RESPONSES:
        x = info[name][:, monitored]
        out[f"peak_{name}"] = jnp.max(jnp.abs(x))
        out[f"rms_{name}"] = jnp.sqrt(jnp.mean(x**2))
    force = info["force_applied"]
    out["peak_force"] = jnp.max(jnp.abs(force))
    out["mean_abs_force"] = jnp.mean(jnp.abs(force))
    return out


def _rollout(env: Env, policy, params: EnvParams):
    obs, state = env.reset(None, params)

    def body(carry, _):
        state, obs = carry
        action = policy(obs)
        obs, state, reward, _, _, info = env.step(None, state, action, params)
        return (state, obs), (reward, info)

    _, (rewards, info) = jax.lax.scan(body, (state, obs), None, length=env.episode_steps)
    return rewards, info


def _scored(env: Env, policy, params: EnvParams):
    """``(metrics, info histories)`` of one episode under ``policy(obs)``: the response metrics
    (:func:`history_metrics`) and the mean reward."""
    rewards, info = _rollout(env, policy, params)
    m = history_metrics(info, params.monitored)
    m["mean_reward"] = rewards.mean()
    return m, info


def make_abstaining_evaluator(env: Env, abstaining):
    """jit(vmap) ``metrics(learner_params, margin, env_params)`` over runs, for an abstaining greedy
    policy ``abstaining(learner_params, obs, margin) -> action`` (a learner's ``abstain``,
    :class:`jaxrl_delay.learn.contract.CanAbstain`): each run has its own margin."""

    def metrics_one(learner_params, margin, params):
        m, info = _scored(env, lambda obs: abstaining(learner_params, obs, margin), params)
        m["acting_fraction"] = jnp.mean(info["force_commanded"] != 0)  # steps that command a force
        return m

    return jax.jit(jax.vmap(metrics_one))


def uncontrolled_rollout(env: Env, params: EnvParams):
    """The structure with the actuator switched off (every force level, or the force cap, zero)."""
    silent = params.replace(force_levels=jnp.zeros_like(params.force_levels),
                            force_caps=jnp.zeros_like(params.force_caps))
    action = jnp.zeros((env.action_dim,), jnp.float32) if env.action_dim else jnp.zeros((), jnp.int32)
    return _rollout(env, lambda obs: action, silent)


def make_evaluator(env: Env, greedy):
    """jit(vmap) functions over runs: metrics of greedy policies (``greedy(learner_params, obs)``),
    and full histories."""

    def metrics_one(learner_params, params):
        return _scored(env, lambda obs: greedy(learner_params, obs), params)[0]

    def histories_one(learner_params, params):
        return _rollout(env, lambda obs: greedy(learner_params, obs), params)[1]

    return jax.jit(jax.vmap(metrics_one)), jax.jit(jax.vmap(histories_one))


# One compiled rollout per env (a static, hashable argument), reused for every record and motion.
_uncontrolled_jit = jax.jit(uncontrolled_rollout, static_argnums=0)


def uncontrolled_history(env: Env, params: EnvParams) -> dict:
    """Response histories of the uncontrolled structure for a single (unbatched) EnvParams."""
    _, info = _uncontrolled_jit(env, params)
    return {k: np.asarray(v) for k, v in info.items()}


def uncontrolled_metrics(env: Env, params: EnvParams) -> dict:
    """Metrics of the uncontrolled structure for a single (unbatched) EnvParams."""
    info = uncontrolled_history(env, params)
    return {k: float(v) for k, v in history_metrics(info, params.monitored).items()}
