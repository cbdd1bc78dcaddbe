"""The NumPy peer of the structural env's step: the same physics as :mod:`jaxrl_delay.envs.structural`,
written as the plain NumPy/Python loop a user of a NumPy-based RL library writes.

The matrices are the package's own (``make_params``): the peer re-implements the step, not the
physics model, and ``tests/test_numpy_peer.py`` checks it against the env, step for step, in float64.

One step (:meth:`NumpyPeer.step`), the same as ``structural.Env.step`` with the default observation:

1. ``commanded = force_levels[action]`` [N]; the applied force is the command of step ``t - delay``
   (zero before one has arrived);
2. ``x' = phi x + gamma_f applied + g[t]``, where ``g[t] = gamma_g @ ground_windows[t]`` is the
   ground's part of the state update, computed once for the whole record (the record is known);
3. the monitored floor's displacement, velocity and acceleration at the step's end (from
   ``out_x/out_f/out_g``); the reward ``sum_i w_i (1 - |r_i| / r_max_i) - c
   |force|`` (the applied force, or the commanded one with ``penalise_commanded``); the observation
   ``(u, u_prev1, u_prev2, v, a, ag) / sensor_scale``;
4. ``truncated`` once ``episode_steps`` steps are done (never ``terminated``).

Every quantity is a *lane*: a Python float for one env, or an ``(n_envs,)`` array for a batch of
envs that step in lockstep (each with its own params and delay). The same arithmetic serves both,
and each gets its fastest form: one env is scalar Python arithmetic (about 2 us a step here, against
about 20 us for one-element arrays), a batch is elementwise NumPy over the env axis. A matrix is a
list of rows of lanes, and a mat-vec a sum over its columns.

:class:`NumpyStructuralEnv` wraps one env as a ``gymnasium.Env`` (gymnasium is optional: the module
imports without it, and without jax).
"""

from __future__ import annotations

import collections
from typing import ClassVar

import numpy as np

try:
    import gymnasium as gym
except ImportError:  # pragma: no cover - exercised only without the extra
    gym = None

INSTALL_HINT = "needs gymnasium (and, for training, stable-baselines3 and torch): pip install -e .[sb3]"


def _lanes(array, batched: bool, dtype):
    """``array`` (env axis first when batched) as nested lists of lanes: floats, or (n_envs,) arrays."""
    a = np.asarray(array, dtype)
    if not batched:
        return a.tolist()
    moved = np.moveaxis(a, 0, -1)  # the env axis last: every lane is one contiguous (n_envs,) row

    def nest(x):
        return np.ascontiguousarray(x) if x.ndim == 1 else [nest(row) for row in x]

    return nest(moved)


def _matvec(rows, x) -> list:
    """``[sum_j row[j] x[j] for row in rows]`` over lanes."""
    out = []
    for row in rows:
        total = row[0] * x[0]
        for j in range(1, len(x)):
            total = total + row[j] * x[j]
        out.append(total)
    return out


class _Line:
    """One env's delay line: ``push(command)`` returns the command of ``delay`` pushes ago (0 first)."""

    def __init__(self, delay: int):
        self.delay = delay

    def reset(self):
        self.queue = collections.deque((0.0,) * self.delay, maxlen=self.delay) if self.delay else None

    def push(self, commanded):
        if self.queue is None:
            return commanded
        applied = self.queue[0]
        self.queue.append(commanded)
        return applied


class _Ring:
    """A batch's delay lines: one (n_envs, d_max + 1) ring buffer with a shared head, per-env delays."""

    def __init__(self, delays: np.ndarray, d_max: int, dtype):
        self.delays, self.size, self.dtype = delays, d_max + 1, dtype
        self.rows = np.arange(delays.shape[0])

    def reset(self):
        self.buffer = np.zeros((self.rows.shape[0], self.size), self.dtype)
        self.head = 0

    def push(self, commanded):
        self.head = (self.head + 1) % self.size
        self.buffer[:, self.head] = commanded
        return self.buffer[self.rows, (self.head - self.delays) % self.size]


class NumpyPeer:
    """The structural env's step on host arrays, for one env or a lockstep batch (see the module).

    ``params``: one ``EnvParams`` (``make_params``) of the paper's face (one device, the response
    reward and observation, no actuator lag), or a stack of them (``stack_params``: then every lane
    is an ``(n_envs,)`` array of ``dtype``). One env always computes in Python floats (float64).
    ``reset()`` returns the first observation; ``step(action)`` returns ``(obs, reward, truncated,
    applied)``, with an int action for one env and an ``(n_envs,)`` int array for a batch.
    """

    def __init__(self, params, dtype=np.float64):
        self.batched = np.ndim(params.delay) == 1
        self.n_envs = int(np.shape(params.delay)[0]) if self.batched else None
        lanes = lambda a: _lanes(a, self.batched, dtype)  # noqa: E731
        m, acc = int(params.monitored), int(params.acceleration_row)  # out_x rows: 2 relative, 3 absolute
        rows = (0, 1, acc)  # displacement, velocity, and the acceleration of the reward and observation
        gamma_f = np.asarray(params.gamma_f, np.float64)  # ([n,] n_x): a one-device env has no device axis
        out_f = np.asarray(params.out_f)  # ([n,] 4, floors)
        n_floors = int(np.shape(params.out_x)[-2])
        if gamma_f.shape[-1] != 2 * n_floors or out_f.shape[-1] != n_floors:
            raise ValueError(f"params: the NumPy peer steps one device without a lag; got gamma_f of shape "
                             f"{gamma_f.shape} for {n_floors} floors")
        windows = np.asarray(params.ground_windows, np.float64)  # ([n,] T, S+1)
        gamma_g = np.asarray(params.gamma_g, np.float64)  # ([n,] 2n, S+1)
        ground_x = np.einsum("...ts,...is->t...i", windows, gamma_g)  # (T, [n,] 2n)
        self.episode_steps = windows.shape[-2]
        self.n_states = 2 * n_floors
        self.d_max_steps = int(np.shape(params.predict_pending)[-2])  # one device: a row per step in flight
        self.n_actions = int(np.shape(params.force_levels)[-1])
        self.m = m
        self.phi, self.gamma_f = lanes(params.phi), lanes(gamma_f)
        self.out_x = lanes(np.asarray(params.out_x)[..., rows, m, :])
        self.out_f = lanes(out_f[..., rows, m])
        self.out_g = lanes(np.asarray(params.out_g)[..., rows, m])
        self.scale, self.rmax = lanes(params.sensor_scale), lanes(params.reward_scale)
        self.weights, self.penalty = lanes(params.reward_weights), lanes(params.force_penalty)
        self.penalise_commanded = np.asarray(params.penalise_commanded) > 0
        # The record, per step: the ground's part of the update and the sample at the step's end.
        if self.batched:
            self.ground_x = [_lanes(g, True, dtype) for g in ground_x]
            self.ground_end = [np.ascontiguousarray(w, dtype) for w in np.moveaxis(windows[..., -1], -1, 0)]
            self.ground_start0 = np.asarray(windows[:, 0, 0], dtype)
            self.levels = np.asarray(params.force_levels, dtype)
            self.line = _Ring(np.asarray(params.delay, np.int64), self.d_max_steps, dtype)
        else:
            self.ground_x = ground_x.tolist()
            self.ground_end = windows[:, -1].tolist()
            self.ground_start0 = float(windows[0, 0])
            self.levels = np.asarray(params.force_levels, np.float64).tolist()
            self.penalise_commanded = bool(self.penalise_commanded)
            self.line = _Line(int(params.delay))
        self.delay = np.asarray(params.delay, np.int64) if self.batched else int(params.delay)
        self.zero = np.zeros(self.n_envs, dtype) if self.batched else 0.0

    def _pack(self, lanes):
        if self.batched:
            return np.stack(lanes, axis=1)
        return np.array(lanes, dtype=np.float32)  # a new array each step: SB3 keeps the last one

    def reset(self):
        """Rest, no force in flight; the first observation (only the ground's term is non-zero)."""
        self.t = 0
        self.x = [self.zero] * self.n_states
        self.u_prev = (self.zero, self.zero)  # the monitored displacement one and two steps ago
        self.line.reset()
        ag, s, og = self.ground_start0, self.scale, self.out_g
        return self._pack([og[0] * ag / s[0], self.zero, self.zero, og[1] * ag / s[3], og[2] * ag / s[4], ag / s[5]])

    def step(self, action):
        """Advance one control step: ``(obs, reward, truncated, applied force [N])``."""
        commanded = self.levels[action] if not self.batched else self.levels[self.line.rows, action]
        applied = self.line.push(commanded)
        t = self.t
        tt = t if t < self.episode_steps else self.episode_steps - 1
        ground = self.ground_end[tt]
        gf, gx = self.gamma_f, self.ground_x[tt]
        x_before = self.x
        x = _matvec(self.phi, x_before)
        for i in range(self.n_states):
            x[i] = x[i] + gf[i] * applied + gx[i]
        self.x = x
        of, og = self.out_f, self.out_g
        u, v, a = _matvec(self.out_x, x)
        u = u + of[0] * applied + og[0] * ground
        v = v + of[1] * applied + og[1] * ground
        a = a + of[2] * applied + og[2] * ground
        self.u_prev = u_prev = (x_before[self.m], self.u_prev[0])
        self.t = t + 1
        w, rmax = self.weights, self.rmax
        if self.batched:
            penalised = np.where(self.penalise_commanded, abs(commanded), abs(applied))
        else:
            penalised = abs(commanded if self.penalise_commanded else applied)
        reward = (w[0] * (1.0 - abs(u) / rmax[0]) + w[1] * (1.0 - abs(v) / rmax[1])
                  + w[2] * (1.0 - abs(a) / rmax[2]) - self.penalty * penalised)
        s = self.scale
        obs = self._pack([u / s[0], u_prev[0] / s[1], u_prev[1] / s[2], v / s[3], a / s[4], ground / s[5]])
        return obs, reward, self.t >= self.episode_steps, applied

    def rollout(self, actions, record: bool = False):
        """``len(actions)`` steps from reset: the per-env sums of reward and observation, or with
        ``record`` the per-step obs, reward, applied force and state ``x`` (stacked)."""
        self.reset()
        if record:
            hist = {"obs": [], "reward": [], "applied": [], "x": []}
            for a in actions:
                obs, reward, _, applied = self.step(a)
                for key, value in (("obs", obs), ("reward", reward), ("applied", applied), ("x", self.x)):
                    hist[key].append(np.stack(value, axis=-1) if key == "x" else value)
            return {k: np.stack(v) for k, v in hist.items()}
        reward_sum, obs_sum = 0.0, 0.0
        for a in actions:
            obs, reward, _, _ = self.step(a)
            reward_sum = reward_sum + reward
            obs_sum = obs_sum + obs
        return reward_sum, obs_sum


_Base = gym.Env if gym is not None else object


class NumpyStructuralEnv(_Base):
    """One env of :class:`NumpyPeer` as a ``gymnasium.Env`` (Python floats, float64).

    ``info`` holds the applied and the commanded force [N], as the JAX adapter's does. The env is
    deterministic given its params; ``reset(seed=...)`` seeds only ``self.np_random``.
    """

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(self, params):
        if gym is None:
            raise ImportError(f"NumpyStructuralEnv {INSTALL_HINT}")
        super().__init__()
        if np.ndim(params.delay) != 0:
            raise ValueError("NumpyStructuralEnv needs the EnvParams of ONE env (params.delay must be a scalar)")
        self.peer = NumpyPeer(params)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(6,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(self.peer.n_actions)
        self._ready = False

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._ready = True
        return self.peer.reset(), {}

    def step(self, action):
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        peer = self.peer
        commanded = peer.levels[action]
        obs, reward, truncated, applied = peer.step(action)
        return obs, reward, False, truncated, {"force_applied": applied, "force_commanded": commanded}
