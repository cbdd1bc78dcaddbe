"""Training throughput: env-steps/s of the JAX DQN trainer with learning, beside SB3's DQN.

What is timed: whole training episodes of ``train.make_batched`` (jit + shard_map over the host
devices + vmap over runs), one jitted call per episode, after the program is compiled (AOT,
timed separately) and warmed up. Every timed episode learns (``train_every = 4``, one update of
batch 50 per round, MLP 6-40-40-11, Adam); the first episode of a run, which only collects
(learning starts after one episode), is timed on its own as ``collect_episode_s``.
env-steps/s = real runs x episode steps / wall seconds (padding runs added to fill the
devices are not counted). The run counts are timed round-robin, one episode each per round,
because this machine's speed drifts 2-3x over an hour; best and median of the rounds.

Runs: as the runner builds them (``structure=paper_matched ground_motion=default agent=dqn methods=paper``:
``default_motion()``, delays 0 / 5 / 10 s, the one-step and the paper's filtered target), taken in
the order seed, delay, method, so every run count mixes them evenly; 6000-step episodes,
``env.d_max_steps=1000``; the DQN defaults (buffer 60000 transitions = 10 episodes, Huber loss,
gradient clipping 10).

Beside it, in the same process (``benchmarks/sb3_peer.py``): Stable-Baselines3's DQN on the same
environment (delay 5 s) with matched settings (MLP 40-40, batch 50, train_freq 4, gradient_steps
1, buffer 60000, learning_starts and target_update_interval one episode, Adam 1e-3, Huber,
max_grad_norm 10, torch on 1 thread), in two setups timed side by side, round-robin:

* ``numpy``: the env stepped in plain NumPy/Python (``sb3_peer.NumpyStructuralEnv``, a float64
  copy of the project's EnvParams), which is what an SB3 user would write;
* ``jax_adapter``: the JAX env through ``jaxrl_delay.envs.gym_adapter`` (one jitted call per step).

After a warm-up (one collecting episode plus 2000 learning steps) a fixed number of learning
steps is timed, a fresh model per round. The JAX/SB3 ratio is quoted against the FASTER of the
two setups (named in the table and in the JSON as ``sb3.faster_setup``). The env alone (random
actions, no learner; raw and through SB3's ``DummyVecEnv(Monitor(env))``) is timed too.

That the trainer's update equals a plain DQN update on the same batch is checked by the unit
tests (``tests/test_dqn_update.py``: double DQN, target precomputation and observation packing, all
combinations), not here.

Usage:
    python benchmarks/bench_train.py                  # full (~4 min)
    python benchmarks/bench_train.py --quick          # smoke, < 2 min: 1000-step episodes, 1 and 30 runs
    python benchmarks/bench_train.py --skip-sb3       # without Stable-Baselines3
    # --out PATH (default benchmarks/results/bench_train.json, bench_train_quick.json with --quick)
    # --devices N (default 2), --runs 1,6,30,120, --rounds R, --sb3-steps N, --sb3-rounds R,
    # --xla-flags "..."
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import sys
import time
from pathlib import Path

# sb3_peer.py lives beside this file: importable whatever the working directory (or importer).
_HERE = Path(__file__).resolve().parent
if str(_HERE) not in sys.path:
    sys.path.insert(0, str(_HERE))

import harness  # noqa: E402  (these three import neither jax nor torch: XLA flags can still be set below)
import sb3_peer  # noqa: E402
from _provenance import machine, provenance  # noqa: E402

RUN_COUNTS = (1, 6, 30, 120)
EPISODE_STEPS = 6000
D_MAX_STEPS = 1000
DELAYS_S = (0.0, 5.0, 10.0)
TARGET_STEPS_PER_S = 250e3  # at 30 runs
TARGET_SB3_RATIO = 150.0  # at 30 runs, against the faster SB3 setup
SB3_KINDS = ("numpy", "jax_adapter")
SB3_WARMUP_STEPS = 2000  # learning steps after the collecting episode, before timing
QUICK = {"episode_steps": 1000, "d_max_steps": 200, "delays_s": (0.0, 0.5, 1.0), "runs": (1, 30), "rounds": 2,
         "sb3_steps": 3000, "sb3_rounds": 1, "env_only_steps": 5000}
FULL = {"sb3_steps": 20000, "sb3_rounds": 2, "env_only_steps": 20000}


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke run, < 2 min: 1000-step episodes, 1 and 30 runs")
    ap.add_argument("--skip-sb3", action="store_true", help="do not run Stable-Baselines3")
    ap.add_argument("--out", default=None, help="JSON path (default benchmarks/results/bench_train[_quick].json)")
    ap.add_argument("--devices", type=int, default=2, help="host devices (XLA_FLAGS device count), default 2")
    ap.add_argument("--runs", default=None, help="comma-separated run counts (default 1,6,30,120; quick 1,30)")
    ap.add_argument("--rounds", type=int, default=None, help="timed episodes per run count (default 3, quick 2)")
    ap.add_argument("--sb3-steps", type=int, default=None, help="timed SB3 env steps per setup and round "
                    "(default 20000, quick 3000)")
    ap.add_argument("--sb3-rounds", type=int, default=None, help="SB3 rounds, setups interleaved, a fresh model "
                    "each (default 2, quick 1)")
    ap.add_argument("--xla-flags", default="", help="extra XLA flags, appended to XLA_FLAGS")
    args = ap.parse_args(argv)
    if args.devices < 1:
        ap.error("--devices must be at least 1")
    q = args.quick
    args.episode_steps = QUICK["episode_steps"] if q else EPISODE_STEPS
    args.d_max_steps = QUICK["d_max_steps"] if q else D_MAX_STEPS
    args.delays_s = QUICK["delays_s"] if q else DELAYS_S
    args.sb3_delay_s = args.delays_s[1]
    args.run_counts = tuple(int(x) for x in args.runs.split(",")) if args.runs else (QUICK["runs"] if q else RUN_COUNTS)
    if any(n < 1 for n in args.run_counts):
        ap.error("--runs must be positive")
    if args.rounds is not None and args.rounds < 1:
        ap.error("--rounds must be at least 1")
    if args.sb3_rounds is not None and args.sb3_rounds < 1:
        ap.error("--sb3-rounds must be at least 1")
    defaults = QUICK if q else FULL
    args.rounds = args.rounds or (QUICK["rounds"] if q else 3)
    args.sb3_steps = args.sb3_steps or defaults["sb3_steps"]
    args.sb3_rounds = args.sb3_rounds or defaults["sb3_rounds"]
    args.env_only_steps = defaults["env_only_steps"]
    return args


if __name__ == "__main__":
    ARGS = parse_args()
    harness.configure_xla(ARGS.devices, ARGS.xla_flags)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxrl_delay.learn import trainer as train  # noqa: E402


def maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def device_memory() -> list | None:
    stats = []
    for d in jax.local_devices():
        try:
            s = d.memory_stats()
        except Exception:  # noqa: BLE001  (a backend without it)
            s = None
        if s:
            stats.append({k: s[k] for k in ("bytes_in_use", "peak_bytes_in_use", "bytes_limit") if k in s})
    return stats or None


# --------------------------------------------------------------------------------------------
# Set-up: the runs
# --------------------------------------------------------------------------------------------


class Setup:
    """The runs as the runner builds them (``methods=paper``: one-step and filtered targets) for the
    largest run count; each run count takes the first ``n`` in the order seed, delay, method."""

    def __init__(self, args):
        steps, n_max = args.episode_steps, max(args.run_counts)
        seeds = ",".join(str(s) for s in range(-(-n_max // (2 * len(args.delays_s)))))
        # The replay holds 10 episodes (60000 transitions at 6000 steps, the default), also in --quick.
        self.exp = harness.experiment([
            "structure=paper_matched", "ground_motion=default", "agent=dqn", "methods=paper",
            f"env.episode_steps={steps}",
            f"env.d_max_steps={args.d_max_steps}", f"grid.delays=[{','.join(map(str, args.delays_s))}]",
            f"grid.seeds=[{seeds}]", f"agent.buffer_transitions={10 * steps}", "eval.records=[]"])
        self.spec = self.exp.train_spec
        self.env, self.agent = self.spec.env, self.spec.agent
        self.params = self.exp.env_params
        self.filter_lengths = {d: f.length for d, f in self.exp.filters.items()}
        self.l_max = self.exp.l_max
        runs = self.exp.runs
        self.order = sorted(range(len(runs)), key=lambda i: (runs[i].seed, runs[i].delay, runs[i].method != "one_step"))

    def runs(self, n: int):
        """The RunParams of the first ``n`` runs, and their (delay, method)."""
        index = np.asarray(self.order[:n])
        keys = [(self.exp.runs[i].delay, self.exp.runs[i].method) for i in index]
        return jax.tree.map(lambda x: x[index], self.exp.run_params), keys


# --------------------------------------------------------------------------------------------
# Cases: one compiled program and its state per run count
# --------------------------------------------------------------------------------------------


class Case:
    def __init__(self, name: str, setup: Setup, n: int):
        self.name, self.n = name, n
        n_dev = len(jax.local_devices())
        runs, self.keys = setup.runs(n)
        self.runs, _ = train.pad_runs(runs, n_dev)
        self.n_padded = int(jax.tree.leaves(self.runs)[0].shape[0])
        self.steps = setup.env.episode_steps
        self.updates = (self.steps // setup.agent.train_every) * setup.agent.updates_per_step
        init, chunk = train.make_batched(setup.spec)
        # One episode per call: n_episodes = 1 is static (dropped from the compiled call), the
        # trip count is traced (see train.make_batched / train_chunk).
        self.trips = jnp.int32(1)
        t0 = time.perf_counter()
        self.states = init(self.runs)
        jax.block_until_ready(self.states)
        self.init_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        self.compiled = chunk.jitted.lower(self.states, self.runs, 0, 1, self.trips).compile()
        self.compile_s = time.perf_counter() - t0
        self.walls, self.cpus = [], []
        # The first call of a fresh executable carries one-off costs: a throw-away episode first.
        self.episode = 0
        self.first_call_s = self.step()[0]
        self.states, self.episode = init(self.runs), 0
        # Episode 0 only collects (learning starts after one episode): timed on its own.
        self.collect_s = self.step()[0]
        self.warmup_s = self.step()[0]  # the first learning episode: warm-up
        self.maxrss_mb = maxrss_mb()

    def step(self):
        c0, t0 = time.process_time(), time.perf_counter()
        self.states, self.metrics = self.compiled(self.states, self.runs, self.episode, self.trips)
        jax.block_until_ready((self.states, self.metrics))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        self.episode += 1
        return wall, cpu

    def sample(self):
        wall, cpu = self.step()
        self.walls.append(wall)
        self.cpus.append(cpu)

    def summary(self) -> dict:
        rates = [self.n * self.steps / w for w in self.walls]
        loss = np.asarray(self.metrics["loss"])[: self.n]
        return {
            "runs": self.n,
            "runs_padded": self.n_padded,
            "env_steps_per_s_best": max(rates),
            "env_steps_per_s_median": statistics.median(rates),
            "updates_per_s_best": max(rates) * self.updates / self.steps,
            "episode_wall_s": self.walls,
            "episode_cpu_s": self.cpus,
            "cpu_utilisation": statistics.median(c / w for c, w in zip(self.cpus, self.walls)),
            "compile_s": self.compile_s,
            "init_s": self.init_s,
            "first_call_s": self.first_call_s,
            "collect_episode_s": self.collect_s,
            "warmup_episode_s": self.warmup_s,
            "maxrss_mb_after_setup": self.maxrss_mb,
            "loss_last_episode_finite": bool(np.all(np.isfinite(loss))),
        }


# --------------------------------------------------------------------------------------------
# Stable-Baselines3 (benchmarks/sb3_peer.py)
# --------------------------------------------------------------------------------------------


def bench_sb3_setups(setup: Setup, args) -> dict:
    """SB3 DQN on the NumPy env copy and through the JAX adapter, round-robin, plus env-only rates."""
    env, params = setup.env, setup.params[args.sb3_delay_s]
    out = {"delay_s": args.sb3_delay_s, "settings": None, "env_only": [], "setups": {}}

    env_cases = [(kind, vec) for vec in (False, True) for kind in SB3_KINDS]
    env_rates = {c: [] for c in env_cases}
    for _ in range(args.sb3_rounds):
        for kind, vec in env_cases:
            r = sb3_peer.bench_env_only(env, params, args.env_only_steps, kind, through_vecenv=vec)
            if "skipped" in r:
                return {"skipped": r["skipped"]}
            env_rates[(kind, vec)].append(r["env_steps_per_s"])
    for (kind, vec), rates in env_rates.items():
        out["env_only"].append({"env_kind": kind, "through_vecenv": vec, "env_steps_per_s_best": max(rates),
                                "env_steps_per_s_median": statistics.median(rates),
                                "us_per_step_best": 1e6 / max(rates), "timed_steps": args.env_only_steps})
        label = f"{kind}{' via DummyVecEnv+Monitor' if vec else ' (raw)'}"
        print(f"  env only, {label:<34s} {max(rates):>10,.0f} steps/s ({1e6 / max(rates):5.1f} us/step)", flush=True)

    runs = {k: [] for k in SB3_KINDS}
    for _ in range(args.sb3_rounds):  # a fresh model per round, setups interleaved
        for kind in SB3_KINDS:
            r = sb3_peer.bench_sb3(env, params, args.sb3_steps, SB3_WARMUP_STEPS, kind, agent=setup.agent)
            if "skipped" in r:
                return {"skipped": r["skipped"]}
            runs[kind].append(r)
            print(f"  SB3 DQN on {kind:<12s}: {r['env_steps_per_s']:8,.0f} env-steps/s ({r['timed_steps']} steps "
                  f"in {r['wall_s']:.1f} s, cpu {r['cpu_s']:.1f} s, {r['gradient_updates_timed']} updates; "
                  f"warm-up {r['warmup_s']:.1f} s)", flush=True)
    for kind, rs in runs.items():
        rates = [r["env_steps_per_s"] for r in rs]
        out["setups"][kind] = {"env_steps_per_s_best": max(rates), "env_steps_per_s_median": statistics.median(rates),
                               "env": rs[0]["env"], "rounds": rs}
    first = runs[SB3_KINDS[0]][0]
    out["settings"] = first["settings"]
    out["torch_threads"] = first["torch_threads"]
    out["timed_steps"] = args.sb3_steps
    out["warmup_steps"] = first["warmup_steps"]
    best = {k: v["env_steps_per_s_best"] for k, v in out["setups"].items()}
    out["faster_setup"] = max(best, key=best.get)
    out["env_steps_per_s"] = best[out["faster_setup"]]  # the figure the JAX ratios are quoted against
    out["env_steps_per_s_median"] = out["setups"][out["faster_setup"]]["env_steps_per_s_median"]
    out["numpy_over_jax_adapter"] = best["numpy"] / best["jax_adapter"]
    return out


# --------------------------------------------------------------------------------------------
# Main
# --------------------------------------------------------------------------------------------


def fmt(r: float) -> str:
    return f"{r / 1e3:8.1f}k" if r >= 1e3 else f"{r:8.1f} "


def main(args) -> dict:
    t_start = time.perf_counter()
    name = "bench_train_quick.json" if args.quick else "bench_train.json"
    out_path = Path(args.out) if args.out else _HERE / "results" / name
    result = {"provenance": provenance(), "machine": machine(), "settings": {
        "quick": args.quick, "episode_steps": args.episode_steps, "d_max_steps": args.d_max_steps,
        "delays_s": list(args.delays_s), "run_counts": list(args.run_counts), "rounds": args.rounds,
        "sb3_steps": args.sb3_steps, "sb3_rounds": args.sb3_rounds, "sb3_warmup_steps": SB3_WARMUP_STEPS,
        "env_only_steps": args.env_only_steps,
        "structure": "paper_matched", "motion": "default_motion()",
    }}
    setup = Setup(args)
    result["settings"]["filter_lengths"] = {str(k): v for k, v in setup.filter_lengths.items()}
    result["settings"]["l_max"] = setup.l_max
    result["settings"]["agent"] = {**setup.agent.__dict__, "hidden": list(setup.agent.hidden)}
    print(f"devices {len(jax.local_devices())}, XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}, "
          f"episode {args.episode_steps} steps, filter lengths {setup.filter_lengths}, "
          f"package {result['machine']['package']}", flush=True)

    cases = []
    rss0 = maxrss_mb()
    for n in args.run_counts:
        cases.append(Case(f"jax_{n}", setup, n))
        c = cases[-1]
        print(f"  {c.name}: compile {c.compile_s:.1f} s, collect episode {c.collect_s:.2f} s, "
              f"first learning episode {c.warmup_s:.2f} s, maxrss {c.maxrss_mb:.0f} MB", flush=True)
    for _ in range(args.rounds):
        for c in cases:
            c.sample()
    result["jax"] = {c.name: c.summary() for c in cases}
    result["memory"] = {"maxrss_mb_before_cases": rss0, "maxrss_mb_after_jax": maxrss_mb(),
                        "device_memory_stats": device_memory()}

    if args.skip_sb3:
        result["sb3"] = {"skipped": "--skip-sb3"}
    else:
        print(f"SB3 DQN (delay {args.sb3_delay_s} s), setups {', '.join(SB3_KINDS)}, {args.sb3_rounds} round(s): "
              f"warm-up {args.episode_steps + SB3_WARMUP_STEPS} steps, then {args.sb3_steps} timed steps ...",
              flush=True)
        result["sb3"] = bench_sb3_setups(setup, args)
        if "skipped" in result["sb3"]:
            print(f"SB3 skipped: {result['sb3']['skipped']}")
    result["memory"]["maxrss_mb_end"] = maxrss_mb()

    sb3 = result["sb3"]
    sb3_rate = sb3.get("env_steps_per_s")
    vs = f"  x SB3 ({sb3['faster_setup']})" if sb3_rate else ""
    print(f"\n{'case':>16s} {'env-steps/s best':>17s} {'median':>10s} {'updates/s':>10s} {'compile':>8s} "
          f"{'cpu util':>8s}{vs}")
    for c in cases:
        s = result["jax"][c.name]
        ratio = f"  {s['env_steps_per_s_best'] / sb3_rate:6.0f}x" if sb3_rate else ""
        print(f"{c.name:>16s} {fmt(s['env_steps_per_s_best']):>17s} {fmt(s['env_steps_per_s_median']):>10s} "
              f"{fmt(s['updates_per_s_best']):>10s} {s['compile_s']:7.1f}s {s['cpu_utilisation']:8.2f}{ratio}")
    if sb3_rate:
        sb3["ratio_against"] = sb3["faster_setup"]
        sb3["ratio_jax_over_sb3"] = {c.name: result["jax"][c.name]["env_steps_per_s_best"] / sb3_rate for c in cases}
        sb3["ratio_jax_over_sb3_median"] = {
            c.name: result["jax"][c.name]["env_steps_per_s_median"] / sb3["env_steps_per_s_median"] for c in cases}
        for kind in SB3_KINDS:
            s = sb3["setups"][kind]
            mark = "  <- the ratios' setup (faster)" if kind == sb3["faster_setup"] else ""
            print(f"{'sb3_' + kind:>16s} {fmt(s['env_steps_per_s_best']):>17s} {fmt(s['env_steps_per_s_median']):>10s}"
                  f"   (1 env, torch {sb3['torch_threads']} thread){mark}")
        print(f"SB3 on the NumPy env copy / through the JAX adapter: {sb3['numpy_over_jax_adapter']:.2f}x")
    print(f"peak RSS {result['memory']['maxrss_mb_end']:.0f} MB; device memory stats: "
          f"{result['memory']['device_memory_stats']}")

    targets_met = {}
    if "jax_30" in result["jax"] and not args.quick:
        r30 = result["jax"]["jax_30"]["env_steps_per_s_best"]
        targets_met["env_steps_per_s_30_runs >= 250k"] = r30 >= TARGET_STEPS_PER_S
        if sb3_rate:
            targets_met[f"jax_30 / sb3 ({sb3['faster_setup']}, the faster) >= 150"] = r30 / sb3_rate >= TARGET_SB3_RATIO
    result["targets_met"] = targets_met
    for k, v in targets_met.items():
        print(f"target {k}: {'met' if v else 'NOT met'}")
    result["machine"]["loadavg_end"] = list(os.getloadavg())
    result["total_s"] = time.perf_counter() - t_start
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(result, indent=2, default=float) + "\n")
    print(f"wrote {out_path} ({result['total_s']:.0f} s)")
    return result


if __name__ == "__main__":
    main(ARGS)
