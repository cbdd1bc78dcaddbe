"""The Stable-Baselines3 peer for ``bench_train.py``, on the NumPy peer of the env.

An honest comparison times the peer in the fastest setup its own users would write. An SB3 user
does not call a jitted JAX function per step; they write the env step in NumPy/Python. That env is
:class:`numpy_peer.NumpyStructuralEnv` (one env of the NumPy peer, Python floats), on the
package's own ``EnvParams``. This module times SB3 on it, next to the same timing through
``jaxrl_delay.envs.gym_adapter`` (one jitted call per step), so the two can be shown side by side.

* :func:`bench_sb3` trains SB3's DQN with ``bench_train.py``'s settings. It times a fixed number
  of learning steps after a warm-up, on either env kind.
* :func:`bench_env_only` times the env alone with random actions and no learner, either raw or
  through SB3's ``DummyVecEnv(Monitor(env))``.

Run it directly for the side-by-side numbers (one process, cases interleaved)::

    python benchmarks/sb3_peer.py                          # delay 5 s, 6000-step episodes, 3000 timed steps (~1 min)
    python benchmarks/sb3_peer.py --steps 1000 --warmup-steps 500 --episode-steps 2000   # smoke

``gymnasium``, ``stable_baselines3`` and ``torch`` are optional (``pip install -e .[sb3]``): without
them the timings are skipped with a message. The module imports without them, and without jax
(loaded only by the ``jax_adapter`` kind and by ``main``), so ``bench_train.py`` can still set XLA
flags first.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from numpy_peer import INSTALL_HINT, NumpyStructuralEnv, gym  # noqa: E402

__all__ = ["SB3_SETTINGS", "bench_env_only", "bench_sb3", "make_peer_env"]

SB3_SETTINGS = ("MlpPolicy net_arch=[40, 40], batch 50, train_freq 4, gradient_steps 1, buffer 60000 "
                "(10 episodes), learning_starts = target_update_interval = one episode, Adam lr 1e-3, "
                "gamma 0.99, Huber, max_grad_norm 10, epsilon 1.0 -> 0.1 over half of each learn() call, "
                "device cpu, torch.set_num_threads(1), 1 env (SB3's DummyVecEnv + Monitor)")


def make_peer_env(env, params, env_kind: str):
    """A ``gymnasium.Env`` of ``env_kind`` on one env's ``params``: ``"numpy"``
    (:class:`numpy_peer.NumpyStructuralEnv`) or ``"jax_adapter"`` (``gym_adapter.make_gym_env``)."""
    if env_kind == "numpy":
        return NumpyStructuralEnv(params)
    if env_kind == "jax_adapter":
        from jaxrl_delay.envs.gym_adapter import make_gym_env

        return make_gym_env(env, params)
    raise ValueError(f"env_kind must be 'numpy' or 'jax_adapter', got {env_kind!r}")


def describe_env(env_kind: str) -> str:
    if env_kind == "numpy":
        return ("NumpyStructuralEnv (benchmarks/numpy_peer.py): the env step in plain NumPy/Python, Python-float "
                "lanes, deque delay line, ground term precomputed; float64 on the package's EnvParams")
    return "jaxrl_delay.envs.gym_adapter: the JAX env, one jitted call per step (state on the device)"


# --------------------------------------------------------------------------------------------
# Timings
# --------------------------------------------------------------------------------------------


def bench_env_only(env, params, steps: int, env_kind: str, *, through_vecenv: bool = False, seed: int = 0,
                   warmup_steps: int = 200) -> dict:
    """env-steps/s of the env alone: uniformly random actions (drawn beforehand), no learner.

    Raw: ``env.step(int(a))`` in a Python loop, with ``reset()`` at truncation. With
    ``through_vecenv``, the env is wrapped the way SB3 wraps it for DQN,
    ``DummyVecEnv([lambda: Monitor(env)])``, and stepped with ``(1,)`` action arrays (that
    path resets by itself).
    """
    if gym is None:
        return {"skipped": f"bench_env_only {INSTALL_HINT}"}
    genv = make_peer_env(env, params, env_kind)
    actions = np.random.default_rng(seed).integers(0, genv.action_space.n, warmup_steps + steps)
    if through_vecenv:
        try:
            from stable_baselines3.common.monitor import Monitor
            from stable_baselines3.common.vec_env import DummyVecEnv
        except ImportError as err:
            return {"skipped": f"stable-baselines3 not installed ({err}); pip install -e .[sb3]"}
        venv = DummyVecEnv([lambda: Monitor(genv)])
        venv.reset()
        blocks = actions.reshape(-1, 1)

        def run(lo, hi):
            for i in range(lo, hi):
                venv.step(blocks[i])
    else:
        genv.reset(seed=seed)
        acts = actions.tolist()

        def run(lo, hi):
            step, reset = genv.step, genv.reset
            for i in range(lo, hi):
                if step(acts[i])[3]:
                    reset()

    run(0, warmup_steps)  # compiles the adapter's jitted step; warms caches
    c0, t0 = time.process_time(), time.perf_counter()
    run(warmup_steps, warmup_steps + steps)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"env_kind": env_kind, "through_vecenv": through_vecenv, "env_steps_per_s": steps / wall,
            "us_per_step": wall / steps * 1e6, "timed_steps": steps, "wall_s": wall, "cpu_s": cpu,
            "env": describe_env(env_kind)}


def bench_sb3(env, params, steps: int, warmup_steps: int, env_kind: str = "numpy", *, agent=None, seed: int = 0,
              torch_threads: int = 1) -> dict:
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
        return {"skipped": f"bench_sb3 {INSTALL_HINT}"}
    episode = env.episode_steps
    if agent is None:
        from jaxrl_delay.learn.dqn import DQNConfig

        agent = DQNConfig(buffer_transitions=10 * episode)
    torch.set_num_threads(torch_threads)
    model = DQN(
        "MlpPolicy", make_peer_env(env, params, env_kind), learning_rate=agent.learning_rate,
        buffer_size=agent.buffer_transitions, learning_starts=episode, batch_size=agent.batch_size, gamma=agent.gamma,
        train_freq=agent.train_every, gradient_steps=agent.updates_per_step, target_update_interval=episode,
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
        "delay_steps": int(params.delay),
        "torch_threads": torch.get_num_threads(),
        "env": describe_env(env_kind),
        "settings": SB3_SETTINGS.replace("60000 (10 episodes)", f"{agent.buffer_transitions}"),
    }


# --------------------------------------------------------------------------------------------
# Side by side
# --------------------------------------------------------------------------------------------


def main(argv=None) -> dict:
    import argparse
    import json
    import os

    from _provenance import machine, provenance

    ap = argparse.ArgumentParser(description="SB3 DQN on the NumPy peer vs on the JAX adapter, side by side")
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

    import jaxrl_delay as jd

    config = jd.EnvConfig(episode_steps=args.episode_steps, d_max_steps=args.d_max_steps)
    structure = jd.preset("paper_matched")
    env = jd.make_env(structure, config)
    params = jd.make_params(structure, jd.default_motion(), config, delay_s=args.delay)
    result = {"provenance": provenance(), "machine": machine(), "settings": vars(args)}

    cases = [("numpy", False), ("jax_adapter", False), ("numpy", True), ("jax_adapter", True)]
    rates = {c: [] for c in cases}
    for _ in range(args.rounds):
        for kind, vec in cases:
            r = bench_env_only(env, params, args.env_steps, kind, through_vecenv=vec)
            if "env_steps_per_s" in r:  # the DummyVecEnv cases need stable-baselines3
                rates[(kind, vec)].append(r["env_steps_per_s"])
            elif kind == "numpy" and not vec:
                print(f"env only: skipped ({r['skipped']})")
    result["env_only"] = []
    print(f"env only ({args.env_steps} random-action steps, best / median of {args.rounds} rounds):")
    for (kind, vec), r in rates.items():
        if not r:
            print(f"  {kind}{' via DummyVecEnv+Monitor' if vec else ''}: skipped (needs gymnasium / stable-baselines3)")
            continue
        row = {"env_kind": kind, "through_vecenv": vec, "env_steps_per_s_best": max(r),
               "env_steps_per_s_median": float(np.median(r)), "us_per_step_best": 1e6 / max(r)}
        result["env_only"].append(row)
        label = f"{kind}{' via DummyVecEnv+Monitor' if vec else ''}"
        print(f"  {label:<40s} {max(r):>10,.0f} / {np.median(r):>10,.0f} steps/s  ({1e6 / max(r):6.1f} us/step)")

    result["sb3"] = {"numpy": [], "jax_adapter": []}
    for _ in range(args.sb3_rounds):  # a fresh model per round, kinds interleaved
        for kind in ("numpy", "jax_adapter"):
            r = bench_sb3(env, params, args.steps, args.warmup_steps, kind)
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
        print(f"SB3 DQN best of {args.sb3_rounds}: NumPy peer {best['numpy']:,.0f}, JAX adapter "
              f"{best['jax_adapter']:,.0f} env-steps/s: {ratio:.2f}x")
    result["machine"]["loadavg_end"] = list(os.getloadavg())
    out = Path(args.out) if args.out else Path(__file__).resolve().parent / "results" / "sb3_peer.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2, default=float) + "\n")
    print(f"wrote {out}")
    return result


if __name__ == "__main__":
    main()
