"""The Stable-Baselines3 peer for ``bench_train.py``, on a plain NumPy/Python copy of the env.

An honest comparison times the peer in the fastest setup its own users would write. An SB3 user
does not call a jitted JAX function per step; they write the env step in NumPy/Python. This
module gives that env and the SB3 timing on it, next to the same timing through
``jaxrl_delay.envs.gym_adapter`` (one jitted call per step), so the two can be shown side by side.

* :func:`host_params` turns one :class:`jaxrl_delay.envs.structural.EnvParams` into float64 host
  arrays (:class:`HostParams`). The physics (phi, gamma, record windows, output matrices,
  reward normalisers, observation scales) is therefore the project's own, from ``make_params``.
* :class:`NumpyStructuralEnv` is a ``gymnasium.Env`` that steps those arrays in pure
  NumPy/Python. It has the same dynamics, delay line, reward, observation and truncation as
  ``structural.Env`` with the default observation, and the same ``info`` keys as the adapter.
* :func:`bench_sb3` trains SB3's DQN with ``bench_train.py``'s settings. It times a fixed number
  of learning steps after a warm-up, on either env kind.
* :func:`bench_env_only` times the env alone with random actions and no learner, either raw or
  through SB3's ``DummyVecEnv(Monitor(env))``.

Run it directly for the side-by-side numbers (one process, cases interleaved)::

    python benchmarks/sb3_peer.py                          # delay 5 s, 6000-step episodes, 3000 timed steps (~1 min)
    python benchmarks/sb3_peer.py --steps 1000 --warmup-steps 500 --episode-steps 2000   # smoke

``gymnasium``, ``stable_baselines3`` and ``torch`` are optional (``pip install -e .[sb3]``).
The module imports without them. It also imports without jax, which is loaded only by
:func:`host_params`' callers and the ``jax_adapter`` kind, so ``bench_train.py`` can still set
XLA flags first.
"""

from __future__ import annotations

import collections
import dataclasses
import time
from typing import Any, ClassVar

import numpy as np

try:
    import gymnasium as gym
except ImportError:  # pragma: no cover - exercised only without the extra
    gym = None

__all__ = [
    "SB3_SETTINGS",
    "HostParams",
    "NumpyStructuralEnv",
    "bench_env_only",
    "bench_sb3",
    "host_params",
    "make_peer_env",
]

_INSTALL_HINT = "needs gymnasium (and, for training, stable-baselines3 and torch): pip install -e .[sb3]"

SB3_SETTINGS = ("MlpPolicy net_arch=[40, 40], batch 50, train_freq 4, gradient_steps 1, buffer 60000 "
                "(10 episodes), learning_starts = target_update_interval = one episode, Adam lr 1e-3, "
                "gamma 0.99, Huber, max_grad_norm 10, epsilon 1.0 -> 0.1 over half of each learn() call, "
                "device cpu, torch.set_num_threads(1), 1 env (SB3's DummyVecEnv + Monitor)")


# --------------------------------------------------------------------------------------------
# Host parameters
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class HostParams:
    """One :class:`~jaxrl_delay.envs.structural.EnvParams` as float64 NumPy arrays and Python scalars.

    ``source`` keeps the original EnvParams, so the ``jax_adapter`` kind can run the same env.
    """

    phi: np.ndarray  # (2n, 2n)
    gamma_f: np.ndarray  # (2n,) per N
    gamma_g: np.ndarray  # (2n, S+1) per m/s^2
    ground_windows: np.ndarray  # (T, S+1) m/s^2; T = episode_steps
    out_x: np.ndarray  # (4, n, 2n)
    out_f: np.ndarray  # (4, n)
    out_g: np.ndarray  # (4, n)
    force_levels: np.ndarray  # (A,) N
    delay: int  # control steps
    response_max: np.ndarray  # (3,)
    obs_scale: np.ndarray  # (6,)
    reward_weights: np.ndarray  # (3,)
    force_penalty_per_newton: float
    penalise_commanded: bool
    monitored: int
    acceleration_row: int
    d_max_steps: int
    source: Any = dataclasses.field(default=None, repr=False)

    @property
    def episode_steps(self) -> int:
        return int(self.ground_windows.shape[0])

    @property
    def n_actions(self) -> int:
        return int(self.force_levels.shape[0])

    @property
    def n_dof(self) -> int:
        return int(self.phi.shape[0]) // 2

    def jax_env(self):
        """The static ``structural.Env`` these params belong to (default observation)."""
        from jaxrl_delay.envs.structural import Env

        return Env(n_dof=self.n_dof, episode_steps=self.episode_steps, d_max_steps=self.d_max_steps,
                   n_actions=self.n_actions)


def host_params(params) -> HostParams:
    """Float64 host copy of one EnvParams (no leading run axis), e.g. from ``make_params``."""
    if np.ndim(params.delay) != 0:
        raise ValueError("host_params needs the EnvParams of ONE environment (params.delay must be a scalar)")
    f64 = lambda v: np.array(v, dtype=np.float64)
    return HostParams(
        phi=f64(params.phi),
        gamma_f=f64(params.gamma_f),
        gamma_g=f64(params.gamma_g),
        ground_windows=f64(params.ground_windows),
        out_x=f64(params.out_x),
        out_f=f64(params.out_f),
        out_g=f64(params.out_g),
        force_levels=f64(params.force_levels),
        delay=int(params.delay),
        response_max=f64(params.response_max),
        obs_scale=f64(params.obs_scale),
        reward_weights=f64(params.reward_weights),
        force_penalty_per_newton=float(params.force_penalty_per_newton),
        penalise_commanded=bool(float(params.penalise_commanded) > 0),
        monitored=int(params.monitored),
        acceleration_row=int(params.acceleration_row),
        d_max_steps=int(np.shape(params.predict_pending)[0]),
        source=params,
    )


# --------------------------------------------------------------------------------------------
# The NumPy/Python env
# --------------------------------------------------------------------------------------------

_Base = gym.Env if gym is not None else object


class NumpyStructuralEnv(_Base):
    """``structural.Env`` with the default observation, stepped in plain NumPy/Python.

    One step does the same as ``structural.Env.step``:

    1. ``commanded = force_levels[action]``. The applied force is the command of step
       ``t - delay``, or zero before one has arrived. The delay line is a
       ``collections.deque(maxlen=delay)`` of zeros: read ``[0]``, then append. That measured
       65 ns against 87 ns for a list ring buffer with a head index.
    2. ``x' = phi x + gamma_f * applied + gamma_g @ ground_windows[t]``. ``gamma_g @ windows``
       is computed once for the whole record at construction.
    3. The responses of the monitored floor come from ``out_x/out_f/out_g`` at the step's end.
       The reward is ``sum_i w_i (1 - |r_i| / r_max_i) - c |force|``, using the applied force, or
       the commanded one when ``penalise_commanded``. The observation is
       ``(u, u_prev1, u_prev2, v, a, ag) / obs_scale`` as float32.
    4. ``truncated`` once ``episode_steps`` steps are done. ``terminated`` is never set.

    ``impl="scalar"`` (the default for an SDOF, the only case it supports) holds the state as
    Python floats and does every product as scalar arithmetic. ``impl="numpy"`` (any n_dof)
    does the mat-vecs with NumPy on preallocated arrays. For the SDOF ``paper_matched``
    structure the scalar step is the faster one, so ``impl="auto"`` chooses it. Measured by
    ``bench_env_only``, raw, random actions, on the 2-vCPU box: 1.4 µs/step scalar against
    4.5 µs/step numpy, and 55 µs/step for the JAX adapter. Arithmetic is
    float64. The JAX env runs in float32, so the two agree to float32 rounding.

    The observation is a new float32 array each step. A reused buffer would save about 0.2 µs,
    but SB3's ``DummyVecEnv`` keeps the last step's array as ``info["terminal_observation"]``,
    and a reused buffer would be overwritten under it. ``info`` holds the applied and the
    commanded force [N], as the JAX adapter's does. The env is deterministic given its params.
    ``reset(seed=...)`` seeds only ``self.np_random``.
    """

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(self, params: HostParams, impl: str = "auto"):
        if gym is None:
            raise ImportError(f"NumpyStructuralEnv {_INSTALL_HINT}")
        super().__init__()
        p = params
        if impl == "auto":
            impl = "scalar" if p.n_dof == 1 else "numpy"
        if impl not in ("scalar", "numpy"):
            raise ValueError(f"impl must be 'auto', 'scalar' or 'numpy', got {impl!r}")
        if impl == "scalar" and p.n_dof != 1:
            raise ValueError(f"impl='scalar' supports one degree of freedom only (got n_dof={p.n_dof})")
        if not 0 <= p.delay <= p.d_max_steps or p.delay >= p.episode_steps:
            raise ValueError(f"delay {p.delay} steps outside [0, min(d_max_steps={p.d_max_steps}, episode - 1)]")
        self.params = p
        self.impl = impl
        self._scalar = impl == "scalar"
        self.episode_steps = p.episode_steps
        self.delay = p.delay
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(6,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(p.n_actions)

        m, acc = p.monitored, p.acceleration_row
        rows = (0, 1, acc)  # displacement, velocity, the acceleration in state and reward
        self._out_x = np.ascontiguousarray(p.out_x[rows, m, :])  # (3, 2n)
        self._out_f = [float(v) for v in p.out_f[rows, m]]
        self._out_g = [float(v) for v in p.out_g[rows, m]]
        self._levels = [float(v) for v in p.force_levels]
        self._scale = [float(v) for v in p.obs_scale]
        self._rmax = [float(v) for v in p.response_max]
        self._w = [float(v) for v in p.reward_weights]
        self._pen = float(p.force_penalty_per_newton)
        self._pen_cmd = bool(p.penalise_commanded)
        self._m = m
        # The ground's part of the state update, per step, for the whole record: (T, 2n).
        ground_x = p.ground_windows @ p.gamma_g.T
        self._ag_start0 = float(p.ground_windows[0, 0])
        self._ag_end = p.ground_windows[:, -1].tolist()  # the sample at the end of step t
        if impl == "scalar":
            (self._p00, self._p01), (self._p10, self._p11) = p.phi.tolist()
            self._gf0, self._gf1 = (float(v) for v in p.gamma_f)
            self._gx0 = ground_x[:, 0].tolist()
            self._gx1 = ground_x[:, 1].tolist()
            self._ox = [tuple(r) for r in self._out_x.tolist()]
        else:
            self._phi = p.phi.copy()
            self._gamma_f = p.gamma_f.copy()
            self._ground_x = ground_x
            self._x = np.zeros(2 * p.n_dof)
            self._tmp = np.zeros(2 * p.n_dof)
        self._needs_reset = True

    # -- reset ---------------------------------------------------------------------------------

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        self._up0 = 0.0  # monitored displacement one and two steps ago
        self._up1 = 0.0
        self._line = collections.deque((0.0,) * self.delay, maxlen=self.delay) if self.delay else None
        if self._scalar:
            self._x0 = 0.0
            self._x1 = 0.0
        else:
            self._x[:] = 0.0
        self._needs_reset = False
        # From rest with no force: only the ground's term of the responses is non-zero.
        ag = self._ag_start0
        s = self._scale
        og = self._out_g
        obs = np.array((og[0] * ag / s[0], 0.0, 0.0, og[1] * ag / s[3], og[2] * ag / s[4], ag / s[5]),
                       dtype=np.float32)
        return obs, {}

    def _not_reset(self, action):
        raise RuntimeError("call reset() before step()")

    # -- step ----------------------------------------------------------------------------------

    def step(self, action):
        if self._needs_reset:
            self._not_reset(action)
        commanded = self._levels[action]
        line = self._line
        if line is None:
            applied = commanded
        else:
            applied = line[0]
            line.append(commanded)
        t = self._t
        tt = t if t < self.episode_steps else self.episode_steps - 1
        ag = self._ag_end[tt]
        of, og = self._out_f, self._out_g
        # The state update and the monitored floor's responses: the only part the two impls do differently.
        if self._scalar:  # SDOF, Python floats
            x0, x1 = self._x0, self._x1
            n0 = self._p00 * x0 + self._p01 * x1 + self._gf0 * applied + self._gx0[tt]
            n1 = self._p10 * x0 + self._p11 * x1 + self._gf1 * applied + self._gx1[tt]
            self._x0, self._x1 = n0, n1
            (ou0, ou1), (ov0, ov1), (oa0, oa1) = self._ox
            u = ou0 * n0 + ou1 * n1 + of[0] * applied + og[0] * ag
            v = ov0 * n0 + ov1 * n1 + of[1] * applied + og[1] * ag
            a = oa0 * n0 + oa1 * n1 + of[2] * applied + og[2] * ag
            up0 = x0  # x[monitored] before the step
        else:  # any n_dof, NumPy mat-vecs on preallocated arrays
            x, tmp = self._x, self._tmp
            up0 = float(x[self._m])
            np.matmul(self._phi, x, out=tmp)
            tmp += self._gamma_f * applied
            tmp += self._ground_x[tt]
            x[:] = tmp
            u, v, a = (self._out_x @ x).tolist()
            u += of[0] * applied + og[0] * ag
            v += of[1] * applied + og[1] * ag
            a += of[2] * applied + og[2] * ag
        up1 = self._up0  # and the one before it
        self._up0, self._up1 = up0, up1
        t += 1
        self._t = t
        w, rmax = self._w, self._rmax
        reward = (w[0] * (1.0 - abs(u) / rmax[0]) + w[1] * (1.0 - abs(v) / rmax[1])
                  + w[2] * (1.0 - abs(a) / rmax[2])
                  - self._pen * abs(commanded if self._pen_cmd else applied))
        s = self._scale
        obs = np.array((u / s[0], up0 / s[1], up1 / s[2], v / s[3], a / s[4], ag / s[5]), dtype=np.float32)
        return obs, reward, False, t >= self.episode_steps, {"force_applied": applied, "force_commanded": commanded}


def make_peer_env(params_np: HostParams, env_kind: str, impl: str = "auto"):
    """A ``gymnasium.Env`` of ``env_kind``: ``"numpy"`` (:class:`NumpyStructuralEnv`) or
    ``"jax_adapter"`` (``gym_adapter.make_gym_env`` on ``params_np.source``, the original EnvParams)."""
    if env_kind == "numpy":
        return NumpyStructuralEnv(params_np, impl=impl)
    if env_kind == "jax_adapter":
        if params_np.source is None:
            raise ValueError("env_kind='jax_adapter' needs HostParams made by host_params(EnvParams)")
        from jaxrl_delay.envs.gym_adapter import make_gym_env

        return make_gym_env(params_np.jax_env(), params_np.source)
    raise ValueError(f"env_kind must be 'numpy' or 'jax_adapter', got {env_kind!r}")


def describe_env(env_kind: str, impl: str = "auto", n_dof: int = 1) -> str:
    if env_kind == "numpy":
        chosen = ("scalar" if n_dof == 1 else "numpy") if impl == "auto" else impl
        how = ("Python-float state and scalar arithmetic" if chosen == "scalar"
               else "NumPy mat-vecs on preallocated arrays")
        return (f"NumpyStructuralEnv (benchmarks/sb3_peer.py): the env step in plain NumPy/Python, {how}, "
                "deque delay line, ground term precomputed; float64 copy of the project's EnvParams")
    return "jaxrl_delay.envs.gym_adapter: the JAX env, one jitted call per step (state on the device)"


# --------------------------------------------------------------------------------------------
# Timings
# --------------------------------------------------------------------------------------------


def _versions() -> dict:
    out = {"numpy": np.__version__}
    for name in ("gymnasium", "stable_baselines3", "torch"):
        try:
            out[name] = __import__(name).__version__
        except ImportError:
            out[name] = None
    return out


def bench_env_only(params_np: HostParams, steps: int, env_kind: str, *, impl: str = "auto",
                   through_vecenv: bool = False, seed: int = 0, warmup_steps: int = 200) -> dict:
    """env-steps/s of the env alone: uniformly random actions (drawn beforehand), no learner.

    Raw: ``env.step(int(a))`` in a Python loop, with ``reset()`` at truncation. With
    ``through_vecenv``, the env is wrapped the way SB3 wraps it for DQN,
    ``DummyVecEnv([lambda: Monitor(env)])``, and stepped with ``(1,)`` action arrays (that
    path resets by itself).
    """
    if gym is None:
        return {"skipped": f"bench_env_only {_INSTALL_HINT}"}
    env = make_peer_env(params_np, env_kind, impl)
    actions = np.random.default_rng(seed).integers(0, params_np.n_actions, warmup_steps + steps)
    if through_vecenv:
        try:
            from stable_baselines3.common.monitor import Monitor
            from stable_baselines3.common.vec_env import DummyVecEnv
        except ImportError as err:
            return {"skipped": f"stable-baselines3 not installed ({err}); pip install -e .[sb3]"}
        venv = DummyVecEnv([lambda: Monitor(env)])
        venv.reset()
        blocks = actions.reshape(-1, 1)

        def run(lo, hi):
            for i in range(lo, hi):
                venv.step(blocks[i])
    else:
        env.reset(seed=seed)
        acts = actions.tolist()

        def run(lo, hi):
            step, reset = env.step, env.reset
            for i in range(lo, hi):
                if step(acts[i])[3]:
                    reset()

    run(0, warmup_steps)  # compiles the adapter's jitted step; warms caches
    c0, t0 = time.process_time(), time.perf_counter()
    run(warmup_steps, warmup_steps + steps)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {
        "env_kind": env_kind,
        "through_vecenv": through_vecenv,
        "env_steps_per_s": steps / wall,
        "us_per_step": wall / steps * 1e6,
        "timed_steps": steps,
        "wall_s": wall,
        "cpu_s": cpu,
        "env": describe_env(env_kind, impl, params_np.n_dof),
    }


def bench_sb3(params_np: HostParams, steps: int, warmup_steps: int, env_kind: str = "numpy", *,
              agent=None, impl: str = "auto", seed: int = 0, torch_threads: int = 1) -> dict:
    """Train SB3's DQN on ``env_kind`` with ``bench_train.py``'s settings; time ``steps`` learning steps.

    First ``learn(episode_steps + warmup_steps)``: one collecting episode (learning starts after
    one episode), then ``warmup_steps`` learning steps. Then ``learn(steps,
    reset_num_timesteps=False)`` is timed. That call goes on with the same episode.
    env-steps/s = steps / wall seconds.
    ``agent`` is a ``DQNConfig`` (default ``DQNConfig(buffer_transitions=10 * episode_steps)``,
    as bench_train.py). ``env_kind``: ``"numpy"`` or ``"jax_adapter"``.
    Returns ``{"skipped": reason}`` when stable-baselines3, torch or gymnasium is missing.
    """
    try:
        import torch
        from stable_baselines3 import DQN
    except ImportError as err:
        return {"skipped": f"stable-baselines3/torch not installed ({err}); pip install -e .[sb3]"}
    if gym is None:
        return {"skipped": f"bench_sb3 {_INSTALL_HINT}"}
    episode = params_np.episode_steps
    if agent is None:
        from jaxrl_delay.learn.dqn import DQNConfig

        agent = DQNConfig(buffer_transitions=10 * episode)
    torch.set_num_threads(torch_threads)
    genv = make_peer_env(params_np, env_kind, impl)
    model = DQN(
        "MlpPolicy", genv, learning_rate=agent.learning_rate, buffer_size=agent.buffer_transitions,
        learning_starts=episode, batch_size=agent.batch_size, gamma=agent.gamma, train_freq=agent.train_every,
        gradient_steps=agent.updates_per_step, target_update_interval=episode,
        exploration_fraction=agent.epsilon_decay_fraction, exploration_initial_eps=agent.epsilon_start,
        exploration_final_eps=agent.epsilon_end, max_grad_norm=agent.max_grad_norm,
        policy_kwargs={"net_arch": list(agent.hidden)}, device="cpu", seed=seed, verbose=0,
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=episode + warmup_steps)
    warm_s = time.perf_counter() - t0
    eps_before = float(model.exploration_rate)
    updates_before = int(model._n_updates)
    c0, t0 = time.process_time(), time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {
        "env_kind": env_kind,
        "env_steps_per_s": steps / wall,
        "timed_steps": steps,
        "wall_s": wall,
        "cpu_s": cpu,
        "gradient_updates_timed": int(model._n_updates) - updates_before,
        "epsilon_timed": [eps_before, float(model.exploration_rate)],
        "warmup_s": warm_s,
        "warmup_steps": episode + warmup_steps,
        "episode_steps": episode,
        "delay_steps": params_np.delay,
        "torch_threads": torch.get_num_threads(),
        "versions": _versions(),
        "env": describe_env(env_kind, impl, params_np.n_dof),
        "settings": SB3_SETTINGS.replace("60000 (10 episodes)", f"{agent.buffer_transitions}"),
    }


# --------------------------------------------------------------------------------------------
# Side by side
# --------------------------------------------------------------------------------------------


def main(argv=None) -> dict:
    import argparse
    import json
    import os
    import sys
    from pathlib import Path

    here = str(Path(__file__).resolve().parent)
    if here not in sys.path:
        sys.path.insert(0, here)
    from _provenance import provenance

    ap = argparse.ArgumentParser(description="SB3 DQN on the NumPy env copy vs on the JAX adapter, side by side")
    ap.add_argument("--delay", type=float, default=5.0, help="delay [s] (default 5)")
    ap.add_argument("--episode-steps", type=int, default=6000)
    ap.add_argument("--d-max-steps", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=3000, help="timed SB3 learning steps per env kind")
    ap.add_argument("--warmup-steps", type=int, default=2000, help="SB3 learning steps before timing")
    ap.add_argument("--env-steps", type=int, default=20000, help="timed steps of the env-only loop")
    ap.add_argument("--rounds", type=int, default=3, help="env-only rounds (interleaved)")
    ap.add_argument("--sb3-rounds", type=int, default=2, help="SB3 rounds (kinds interleaved, fresh model each)")
    ap.add_argument("--out", default=None, help="JSON path (default benchmarks/results/sb3_peer.json)")
    args = ap.parse_args(argv)
    os.environ.setdefault("JAX_PLATFORMS", "cpu")

    from jaxrl_delay.envs.structural import EnvConfig, make_params
    from jaxrl_delay.physics.ground_motion import default_motion
    from jaxrl_delay.physics.structure import preset

    config = EnvConfig(episode_steps=args.episode_steps, d_max_steps=args.d_max_steps)
    hp = host_params(make_params(preset("paper_matched"), default_motion(), config, delay_s=args.delay))
    result = {"provenance": provenance(), "settings": vars(args), "versions": _versions(),
              "loadavg_start": list(os.getloadavg())}

    cases = [("numpy", "scalar", False), ("numpy", "numpy", False), ("jax_adapter", "auto", False),
             ("numpy", "scalar", True), ("jax_adapter", "auto", True)]
    rates = {c: [] for c in cases}
    for _ in range(args.rounds):
        for c in cases:
            kind, impl, vec = c
            r = bench_env_only(hp, args.env_steps, kind, impl=impl, through_vecenv=vec)
            if "env_steps_per_s" in r:  # the DummyVecEnv cases need stable-baselines3
                rates[c].append(r["env_steps_per_s"])
    result["env_only"] = []
    print(f"env only ({args.env_steps} random-action steps, best / median of {args.rounds} rounds):")
    for (kind, impl, vec), r in rates.items():
        if not r:
            print(f"  {kind} via DummyVecEnv+Monitor: skipped (stable-baselines3 not installed)")
            continue
        row = {"env_kind": kind, "impl": impl if kind == "numpy" else None, "through_vecenv": vec,
               "env_steps_per_s_best": max(r), "env_steps_per_s_median": float(np.median(r)),
               "us_per_step_best": 1e6 / max(r)}
        result["env_only"].append(row)
        label = f"{kind}{'/' + impl if kind == 'numpy' else ''}{' via DummyVecEnv+Monitor' if vec else ''}"
        print(f"  {label:<40s} {max(r):>10,.0f} / {np.median(r):>10,.0f} steps/s  ({1e6 / max(r):6.1f} us/step)")

    result["sb3"] = {"numpy": [], "jax_adapter": []}
    for _ in range(args.sb3_rounds):  # a fresh model per round, kinds interleaved
        for kind in ("numpy", "jax_adapter"):
            r = bench_sb3(hp, args.steps, args.warmup_steps, kind)
            result["sb3"][kind].append(r)
            if "skipped" in r:
                print(f"SB3 DQN on {kind}: skipped ({r['skipped']})")
            else:
                print(f"SB3 DQN on {kind:<12s}: {r['env_steps_per_s']:8,.0f} env-steps/s "
                      f"({r['timed_steps']} timed steps, {r['wall_s']:.2f} s, cpu {r['cpu_s']:.2f} s, "
                      f"{r['gradient_updates_timed']} updates, eps {r['epsilon_timed'][0]:.2f}->"
                      f"{r['epsilon_timed'][1]:.2f}; warm-up {r['warmup_s']:.1f} s)", flush=True)
    best = {k: max((r["env_steps_per_s"] for r in v if "env_steps_per_s" in r), default=None)
            for k, v in result["sb3"].items()}
    result["sb3_best_env_steps_per_s"] = best
    if all(best.values()):
        ratio = best["numpy"] / best["jax_adapter"]
        result["sb3_numpy_over_jax_adapter"] = ratio
        print(f"SB3 DQN best of {args.sb3_rounds}: NumPy copy {best['numpy']:,.0f}, JAX adapter "
              f"{best['jax_adapter']:,.0f} env-steps/s: {ratio:.2f}x")
    result["loadavg_end"] = list(os.getloadavg())
    out = Path(args.out) if args.out else Path(__file__).resolve().parent / "results" / "sb3_peer.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2, default=float) + "\n")
    print(f"wrote {out}")
    return result


if __name__ == "__main__":
    main()
