"""A Gymnasium view of one JAX environment, for baselines that expect ``gymnasium.Env``.

:func:`make_gym_env` wraps one :class:`jaxrl_delay.envs.structural.Env` and one set of its
:class:`jaxrl_delay.envs.structural.EnvParams` (one structure, ground motion and delay) as a
``gymnasium.Env`` with ``Discrete(n_actions)`` actions (or, for a continuous env, float32
``Box(-1, 1, (action_dim,))`` actions that the env scales by ``force_max``) and a float32 ``Box``
observation.
``reset`` and ``step`` are the JAX env's own functions, jitted once per adapter; the env state
stays on the device and only the observation and the reward come back to the host.

It exists so that Stable-Baselines3 (or any Gymnasium learner) can run on exactly the same
environment as the JAX trainer, e.g. in ``benchmarks/bench_train.py``. It is an optional
extra: gymnasium is imported when an adapter is made, and a missing install raises an
``ImportError`` that says ``pip install -e .[sb3]``.

Conventions follow the JAX env: episodes end only by the time limit (``truncated`` after
``episode_steps`` steps, ``terminated`` never), and the env is deterministic given its params,
so ``reset(seed=...)`` seeds only the Gymnasium RNG (``self.np_random``), which the env does
not use. ``info`` from ``step`` holds the applied and the commanded force [N].
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from .structural import Env, EnvParams

__all__ = ["make_gym_env", "gymnasium_or_raise"]

_INSTALL_HINT = (
    "jaxrl_delay.gym_adapter needs gymnasium, an optional extra. Install it with "
    "`pip install -e .[sb3]` (gymnasium, stable-baselines3 and torch)."
)


def gymnasium_or_raise():
    """Import and return ``gymnasium``, or raise ImportError with the install hint."""
    try:
        import gymnasium
    except ImportError as err:  # pragma: no cover - exercised only without the extra
        raise ImportError(_INSTALL_HINT) from err
    return gymnasium


@functools.lru_cache(maxsize=None)
def _env_class():
    gym = gymnasium_or_raise()
    spaces = gym.spaces

    class JaxGymEnv(gym.Env):
        """``gymnasium.Env`` over one JAX env and one EnvParams (see the module docstring)."""

        metadata = {"render_modes": []}

        def __init__(self, env: Env, params: EnvParams):
            super().__init__()
            self.env = env
            self.params = params
            self.observation_space = spaces.Box(-np.inf, np.inf, shape=(env.observation_size,), dtype=np.float32)
            if env.continuous:
                self.action_space = spaces.Box(-1.0, 1.0, shape=(env.action_dim,), dtype=np.float32)
            else:
                self.action_space = spaces.Discrete(env.n_actions)
            self._reset = jax.jit(lambda: env.reset(None, params))

            def step(state, action):
                obs, state, reward, terminated, truncated, info = env.step(None, state, action, params)
                flags = jax.numpy.stack([terminated, truncated])
                return obs, state, reward, flags, info["force_applied"], info["force_commanded"]

            self._step = jax.jit(step)
            self._state = None

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            obs, self._state = self._reset()
            return np.asarray(obs, dtype=np.float32), {}

        def step(self, action):
            if self._state is None:
                raise RuntimeError("call reset() before step()")
            obs, self._state, reward, flags, applied, commanded = self._step(self._state, self._action(action))
            terminated, truncated = (bool(f) for f in np.asarray(flags))
            info = {"force_applied": float(applied), "force_commanded": float(commanded)}
            return np.asarray(obs, dtype=np.float32), float(reward), terminated, truncated, info

        def _action(self, action):
            # A fixed dtype and shape, so the jitted step compiles once.
            if self.env.continuous:
                return np.asarray(action, dtype=np.float32).reshape(self.env.action_dim)
            return np.int32(action)

    return JaxGymEnv


def make_gym_env(env: Env, params: EnvParams):
    """A ``gymnasium.Env`` running ``env`` under ``params`` (one run: a single delay and motion).

    ``params`` must be one EnvParams (no leading run axis), e.g. from :func:`jaxrl_delay.envs.structural.make_params`.
    """
    if np.ndim(params.delay) != 0:
        raise ValueError("make_gym_env needs the EnvParams of ONE environment (params.delay must be a scalar)")
    return _env_class()(env, params)
