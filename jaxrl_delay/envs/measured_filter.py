"""The reward response filter for any env, measured from the env itself.

The paper probes its structure with one unit command at rest and keeps the envelope of the
displacement. That needs a model (rest, no ground motion, a unit force) and a response that
stands for the reward. For an env known only through the trainer's contract
(:class:`jaxrl_delay.envs.contract.Environment`), :func:`measured_filter` measures what the
filter is meant to capture, how long one action keeps changing the reward, directly:

1. roll out a behaviour policy (uniform random actions) and sample ``n_states`` states along it;
2. from each, play ``horizon`` steps twice with the same keys and the same later actions (common
   random numbers, so a stochastic env's noise cancels): once with the behaviour action at the
   first step, once with ``perturbed_action`` there;
3. record ``|r' - r|`` per step after the action (zero once either rollout has ended), average it
   over the states;
4. take its peak envelope, normalise and cut it at ``threshold``, exactly as
   :func:`jaxrl_delay.envs.response_filter.reflexive_gamma` does for the paper's probe.

Where they differ: the paper measures one response (the displacement) from rest without ground
motion; this measures the reward, wherever the behaviour policy goes, with the env's own noise.
They coincide when the reward is ``-|u| / u_max`` and the probe is one unit command from rest
with no ground motion (``tests/test_measured_filter.py`` checks it on the structural env). With
the full reward (velocity, acceleration, the force penalty) and ground motion, the measured filter
also sees the penalty at the step the force acts and the other responses' decay.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .response_filter import FilterWeights, reflexive_gamma


def reward_differences(env, params, key, *, n_states: int, horizon: int, perturbed_action: int,
                       spacing: int = 1, first_action=None, later_action=None):
    """``(n_states, horizon)`` of ``|r' - r|`` (see the module docstring). ``first_action``: the
    unperturbed first action, ``later_action``: every later one (default: the behaviour policy's
    random ones, shared by both rollouts)."""
    k_reset, k_walk, k_probe = jax.random.split(key, 3)
    _, state0 = env.reset(k_reset, params)

    def walk(state, k):
        ka, ks, kr = jax.random.split(k, 3)
        action = jax.random.randint(ka, (), 0, env.n_actions)
        _, state, _, terminated, truncated, _ = env.step(ks, state, action, params)
        _, fresh = env.reset(kr, params)  # an ended episode starts over: the samples stay on-policy
        state = jax.tree.map(lambda a, b: jnp.where(terminated | truncated, a, b), fresh, state)
        return state, state

    # Every spacing-th state of the walk, the reset state first (a walk of 0 steps is just that).
    _, states = jax.lax.scan(walk, state0, jax.random.split(k_walk, n_states * spacing - 1))
    starts = jax.tree.map(lambda s0, xs: jnp.concatenate([jnp.asarray(s0)[None], xs])[::spacing], state0, states)

    def play(start, first, keys, later):
        def body(carry, x):
            state, alive = carry
            k, action = x
            _, state, reward, terminated, truncated, _ = env.step(k, state, action, params)
            out = jnp.where(alive, reward, 0.0)
            return (state, alive & ~(terminated | truncated)), out

        actions = jnp.concatenate([first[None], later])
        return jax.lax.scan(body, (start, jnp.bool_(True)), (keys, actions))[1]

    def one(start, k):
        kk, ka, kf = jax.random.split(k, 3)
        keys = jax.random.split(kk, horizon)
        later = (jax.random.randint(ka, (horizon - 1,), 0, env.n_actions) if later_action is None
                 else jnp.full((horizon - 1,), later_action, jnp.int32))
        base = jax.random.randint(kf, (), 0, env.n_actions) if first_action is None else jnp.int32(first_action)
        return jnp.abs(play(start, jnp.int32(perturbed_action), keys, later) - play(start, base, keys, later))

    return jax.vmap(one)(starts, jax.random.split(k_probe, n_states))


def measured_filter(env, params, key, *, perturbed_action: int, horizon: int, n_states: int = 64,
                    spacing: int = 10, threshold: float = 0.15, interpolation: str = "geometric",
                    first_action=None, later_action=None) -> FilterWeights:
    """The reflexive gamma function measured from ``env`` (see the module docstring)."""
    if horizon < 2 or n_states < 1 or spacing < 1:
        raise ValueError(f"measured_filter: need horizon >= 2, n_states >= 1, spacing >= 1; got {horizon}, "
                         f"{n_states}, {spacing}")
    diffs = jax.jit(lambda k: reward_differences(env, params, k, n_states=n_states, horizon=horizon,
                                                 perturbed_action=perturbed_action, spacing=spacing,
                                                 first_action=first_action, later_action=later_action))(key)
    return reflexive_gamma(np.asarray(diffs, dtype=np.float64).mean(axis=0), threshold, interpolation)
