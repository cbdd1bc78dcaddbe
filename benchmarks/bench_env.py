"""Environment throughput: env-steps/s of the JAX env against a vectorised NumPy step, side by side.

What one timed call does (JAX): build the action block, reset every environment, then one jitted
``lax.scan`` over K steps of ``vmap(env.step)``, summing each environment's reward and
observation as it goes (so the observation and reward are computed, not dead-code eliminated;
the ``info`` dict is not consumed and XLA drops it). The call is compiled ahead of time and
warmed up once; compile time is reported separately. env-steps/s = n_envs * K / seconds. Where
n_envs divides by the device count, the env axis is also sharded over the host devices (``jit``
with ``NamedSharding``, GSPMD), timed beside the unsharded program.

Actions are pre-generated on the device inside the same jitted call: one (K, n_envs) int32
block from a counter-based integer hash of (seed, step, env) (``--actions hash``, the default;
a few percent of the call). ``jax.random.randint`` for the same block (``--actions randint``)
costs about as much as the whole 1000-env rollout on a small CPU (threefry), so it would
dominate the number. The generation cost of both is timed on its own and written to the JSON
(``action_generation_s``) so it can be subtracted.

The NumPy step is the NumPy peer (``benchmarks/numpy_peer.py``, ``NumpyPeer.rollout``) over a
lockstep batch: the same phi/gamma matrices taken from the EnvParams, elementwise float32 NumPy
over the env axis, a (n_envs, d_max+1) ring buffer with one shared head, the same observation and
reward. It uses the same hashed actions, and the script first asserts that it reproduces the JAX
env's trajectory step by step for a few hundred steps (float32 tolerance) with several delays.

Everything is timed interleaved (round-robin over the cases, best and median of the rounds),
because a shared machine's speed drifts: only ratios from one run mean anything. The JSON
records its own provenance (git commit, CPU, package versions, UTC date). See
benchmarks/README.md.

Usage:
    python benchmarks/bench_env.py            # full: 6000-step episode, 7 rounds (~30 s)
    python benchmarks/bench_env.py --quick    # CI smoke, < 60 s
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import sys
import time
from pathlib import Path

_HERE = Path(__file__).resolve().parent
if str(_HERE) not in sys.path:
    sys.path.insert(0, str(_HERE))

import harness  # noqa: E402  (these two import neither jax nor the package: XLA flags can still be set)
from _provenance import machine, provenance  # noqa: E402

ENV_COUNTS = (1, 30, 1000)
DELAY_S = 5.0  # 500 control steps of 0.01 s
EPISODE_STEPS = 6000
D_MAX_STEPS = 1000
TARGET_STEPS_PER_S = 12e6  # at 1000 environments
TARGET_RATIO = 2.0  # JAX over NumPy
CHECK_DELAYS_S = (0.0, 0.01, 0.03, 0.5, 2.5, 5.0)  # 0, 1, 3, 50, 250, 500 steps
CHECK_STEPS = 600


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="CI smoke: 1000 steps, 3 rounds (< 60 s)")
    ap.add_argument("--out", default=None,
                    help="JSON path (default benchmarks/results/bench_env.json; with --quick, bench_env_quick.json)")
    ap.add_argument("--devices", type=int, default=2, help="host devices (XLA_FLAGS device count), default 2")
    ap.add_argument("--steps", type=int, default=None, help="steps per timed call K (default 6000, quick 1000)")
    ap.add_argument("--repeats", type=int, default=None, help="timed rounds (default 7, quick 3)")
    ap.add_argument("--actions", choices=("hash", "randint"), default="hash", help="how the action block is made")
    args = ap.parse_args(argv)
    if args.devices < 1:
        ap.error("--devices must be at least 1")
    args.steps = args.steps or (1000 if args.quick else EPISODE_STEPS)
    args.repeats = args.repeats or (3 if args.quick else 7)
    if not 1 <= args.steps <= EPISODE_STEPS:
        ap.error(f"--steps must be in [1, {EPISODE_STEPS}]")
    return args


if __name__ == "__main__":
    ARGS = parse_args()
    harness.configure_xla(ARGS.devices)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from jax import lax  # noqa: E402
from jax.sharding import Mesh, NamedSharding  # noqa: E402
from jax.sharding import PartitionSpec as P  # noqa: E402

from jaxrl_delay import EnvConfig, EnvParams, default_motion, make_env, make_params, preset, stack_params  # noqa: E402
from numpy_peer import NumpyPeer  # noqa: E402


# --------------------------------------------------------------------------------------------
# Set-up
# --------------------------------------------------------------------------------------------

CONFIG = EnvConfig(episode_steps=EPISODE_STEPS, d_max_steps=D_MAX_STEPS)
STRUCTURE = preset("paper_matched")
ENV = make_env(STRUCTURE, CONFIG)


def batched_params(n_envs: int, delays_s=None) -> EnvParams:
    """EnvParams with a leading env axis; every environment holds its own copy of every array.

    With ``delays_s`` each environment gets its own delay (and its own make_params call);
    otherwise all have DELAY_S and one make_params result is copied n_envs times.
    """
    motion = default_motion()
    if delays_s is not None:
        return stack_params([make_params(STRUCTURE, motion, CONFIG, d) for d in delays_s])
    one = make_params(STRUCTURE, motion, CONFIG, DELAY_S)
    return jax.tree_util.tree_map(lambda x: jnp.array(np.broadcast_to(np.asarray(x), (n_envs,) + x.shape)), one)


# --------------------------------------------------------------------------------------------
# Actions: the same (K, n_envs) block in JAX and NumPy
# --------------------------------------------------------------------------------------------

_H1, _H2 = 0x7FEB352D, 0x846CA68B  # an integer-mixing hash (xor-shift-multiply, 32 bit)


def hash_actions_jax(seed, steps: int, n_envs: int, n_actions: int):
    """(steps, n_envs) int32 actions in [0, n_actions) from a hash of (seed, step, env)."""
    i = jnp.arange(steps, dtype=jnp.uint32)[:, None] * jnp.uint32(n_envs) + jnp.arange(n_envs, dtype=jnp.uint32)
    x = i ^ seed.astype(jnp.uint32)
    x = (x ^ (x >> 16)) * jnp.uint32(_H1)
    x = (x ^ (x >> 15)) * jnp.uint32(_H2)
    x = x ^ (x >> 16)
    return ((x >> 8) % jnp.uint32(n_actions)).astype(jnp.int32)


def hash_actions_np(seed: int, steps: int, n_envs: int, n_actions: int) -> np.ndarray:
    i = np.arange(steps, dtype=np.uint32)[:, None] * np.uint32(n_envs) + np.arange(n_envs, dtype=np.uint32)
    x = i ^ np.uint32(seed)
    x = (x ^ (x >> np.uint32(16))) * np.uint32(_H1)
    x = (x ^ (x >> np.uint32(15))) * np.uint32(_H2)
    x = x ^ (x >> np.uint32(16))
    return ((x >> np.uint32(8)) % np.uint32(n_actions)).astype(np.int32)


def make_actions(mode: str, seed, steps: int, n_envs: int):
    if mode == "hash":
        return hash_actions_jax(seed, steps, n_envs, ENV.n_actions)
    return jax.random.randint(jax.random.key(seed), (steps, n_envs), 0, ENV.n_actions)


# --------------------------------------------------------------------------------------------
# The JAX rollout: core(actions (K, n), params) -> (reward_sum (n,), obs_sum (n, 6)).
# --------------------------------------------------------------------------------------------

def core_env(actions, params):
    """vmap(env.step) exactly as the package ships it, from reset, K steps, summed per env."""
    n = actions.shape[1]
    key = jax.random.key(0)  # unused by the env (deterministic)
    reset = jax.vmap(ENV.reset, in_axes=(None, 0))
    step = jax.vmap(ENV.step, in_axes=(None, 0, 0, 0))
    _, state = reset(key, params)

    def body(carry, a):
        state, rsum, osum = carry
        obs, state, reward, _, _, _ = step(key, state, a, params)
        return (state, rsum + reward, osum + obs), None

    init = (state, jnp.zeros((n,), jnp.float32), jnp.zeros((n, 6), jnp.float32))
    (_, rsum, osum), _ = lax.scan(body, init, actions)
    return rsum, osum


def env_first_spec(x) -> P:
    return P("e") if x.ndim else P()


def build(params, n: int, steps: int, sharding: str, actions: str):
    """Compile ``seed -> core_env(actions, params)`` ahead of time; returns (call, info).

    info: compile_s (lower + compile), collectives found in the compiled HLO (none expected),
    first_call_s (the warm-up call) and result (the outputs of the warm-up call, on the host).

    sharding: ``none``, or ``gspmd`` (jit with NamedSharding over a 1-D mesh of all devices on
    the env axis; XLA partitions the program).
    """

    def whole(seed, p):
        return core_env(make_actions(actions, seed, steps, n), p)

    info = {}
    if sharding == "none":
        fn = jax.jit(whole)
        args_params = params
    elif sharding == "gspmd":
        mesh = Mesh(np.array(jax.devices()), ("e",))
        shard = jax.tree_util.tree_map(lambda x: NamedSharding(mesh, env_first_spec(x)), params)
        args_params = jax.device_put(params, shard)
        out_sh = (NamedSharding(mesh, P("e")), NamedSharding(mesh, P("e")))
        fn = jax.jit(whole, in_shardings=(NamedSharding(mesh, P()), shard), out_shardings=out_sh)
    else:
        raise ValueError(f"sharding must be 'none' or 'gspmd', got {sharding!r}")
    seed = jnp.uint32(12345)
    t0 = time.perf_counter()
    compiled = fn.lower(seed, args_params).compile()
    info["compile_s"] = time.perf_counter() - t0
    hlo = compiled.as_text() or ""
    collectives = r"\b(all-gather|all-reduce|all-to-all|collective-permute|reduce-scatter)\b"
    info["collectives"] = sorted(set(re.findall(collectives, hlo)))

    def call():
        return jax.block_until_ready(compiled(seed, args_params))

    t0 = time.perf_counter()
    out = call()  # warm-up
    info["first_call_s"] = time.perf_counter() - t0
    info["result"] = tuple(np.asarray(o) for o in out)
    return call, info


def time_action_generation(mode: str, steps: int, n: int) -> float:
    fn = jax.jit(lambda seed: make_actions(mode, seed, steps, n).sum())
    seed = jnp.uint32(7)
    fn(seed).block_until_ready()
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        fn(seed).block_until_ready()
        best = min(best, time.perf_counter() - t0)
    return best


# --------------------------------------------------------------------------------------------
# Checks
# --------------------------------------------------------------------------------------------

def check_numpy_against_env(steps: int = CHECK_STEPS) -> dict:
    """Step-by-step trajectory of the JAX env vs NumPy, several delays, hashed random actions."""
    params = batched_params(len(CHECK_DELAYS_S), CHECK_DELAYS_S)
    n = len(CHECK_DELAYS_S)
    actions = hash_actions_np(2024, steps, n, ENV.n_actions)
    step = jax.vmap(ENV.step, in_axes=(None, 0, 0, 0))

    @jax.jit
    def run(actions, p):
        key = jax.random.key(0)
        _, state = jax.vmap(ENV.reset, in_axes=(None, 0))(key, p)

        def body(state, a):
            obs, state, reward, _, _, info = step(key, state, a, p)
            return state, dict(obs=obs, reward=reward, applied=info["force_applied"], x=state.x)

        return lax.scan(body, state, actions)[1]

    ref = {k: np.asarray(v) for k, v in run(jnp.asarray(actions), params).items()}
    got = NumpyPeer(params, dtype=np.float32).rollout(actions, record=True)
    errors = {}
    for k in ref:
        scale = float(np.abs(ref[k]).max())
        errors[k] = float(np.abs(got[k] - ref[k]).max() / max(scale, 1e-30))
        np.testing.assert_allclose(got[k], ref[k], rtol=1e-4, atol=1e-4 * scale,
                                   err_msg=f"NumPy step disagrees with the JAX env on {k!r}")
    assert np.all(np.abs(ref["applied"]).max(axis=0) > 0), "the check must see a force arrive at every delay"
    return {"steps": steps, "delays_steps": [CONFIG.delay_steps(d) for d in CHECK_DELAYS_S],
            "max_error_relative_to_peak": errors, "rtol": 1e-4, "atol_relative_to_peak": 1e-4}


def rel_err(a, b) -> float:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-30))


# --------------------------------------------------------------------------------------------
# Timing
# --------------------------------------------------------------------------------------------

class Case:
    def __init__(self, name: str, call, work: int, info: dict | None = None):
        self.name, self.call, self.work, self.info = name, call, work, info or {}
        self.samples: list[float] = []
        self.inner = 1

    def calibrate(self, min_sample_s: float):
        t0 = time.perf_counter()
        self.call()
        dt = time.perf_counter() - t0
        self.inner = max(1, int(np.ceil(min_sample_s / max(dt, 1e-9))))

    def sample(self):
        t0 = time.perf_counter()
        for _ in range(self.inner):
            self.call()
        self.samples.append((time.perf_counter() - t0) / self.inner)

    def summary(self) -> dict:
        best, med = min(self.samples), statistics.median(self.samples)
        out = {"steps_per_s_best": self.work / best, "steps_per_s_median": self.work / med,
               "call_s_best": best, "call_s_median": med, "rounds": len(self.samples), "calls_per_round": self.inner}
        for k in ("compile_s", "first_call_s", "collectives", "sharding", "devices_used"):
            if k in self.info:
                out[k] = self.info[k]
        return out


def run_interleaved(cases: list[Case], rounds: int, min_sample_s: float):
    for c in cases:
        c.calibrate(min_sample_s)
    for _ in range(rounds):
        for c in cases:
            c.sample()


def fmt_rate(r: float) -> str:
    return f"{r / 1e6:8.2f}M" if r >= 1e6 else f"{r / 1e3:8.1f}k"


# --------------------------------------------------------------------------------------------
# Main
# --------------------------------------------------------------------------------------------

def main(args) -> dict:
    t_start = time.perf_counter()
    default_name = "bench_env_quick.json" if args.quick else "bench_env.json"
    out_path = Path(args.out) if args.out else Path(__file__).resolve().parent / "results" / default_name
    K, rounds = args.steps, args.repeats
    min_sample = 0.01 if args.quick else 0.05
    n_dev = len(jax.devices())
    print(f"bench_env: K={K} steps/call, {rounds} rounds, devices={n_dev}, actions={args.actions}, "
          f"mode={'quick' if args.quick else 'full'}")

    result = {"benchmark": "bench_env", "provenance": provenance(), "mode": "quick" if args.quick else "full",
              "machine": machine()}
    result["settings"] = {
        "structure": STRUCTURE.name, "motion": "default_motion() (synthetic)",
        "delay_steps": CONFIG.delay_steps(DELAY_S),
        "episode_steps": EPISODE_STEPS, "d_max_steps": D_MAX_STEPS, "steps_per_call": K, "rounds": rounds,
        "actions": args.actions, "dtype": "float32",
        "timed_call_includes": "action block generation on device, reset, K-step lax.scan of the step, "
                               "per-env reward and observation sums; not: compile, host transfer of params",
        "numpy_call_includes": "action block (NumPy: the same hash, or Generator.integers with --actions randint), "
                               "reset, K-step Python loop of the vectorised step, sums",
        "n_devices": len(jax.devices()),
    }

    # 1. The NumPy step reproduces the JAX env.
    t0 = time.perf_counter()
    result["check"] = check_numpy_against_env()
    print(f"check: NumPy == JAX env over {CHECK_STEPS} steps, delays {result['check']['delays_steps']} "
          f"(max err/peak {max(result['check']['max_error_relative_to_peak'].values()):.2e}) "
          f"[{time.perf_counter() - t0:.1f} s]")

    # 2. Action generation alone.
    result["action_generation_s"] = {
        str(n): {m: time_action_generation(m, K, n) for m in ("hash", "randint")} for n in ENV_COUNTS}

    # 3. Main table: JAX env (sharded where divisible, plus unsharded) and NumPy, interleaved.
    seed_np = int(np.uint32(12345))
    cases, configs = [], []
    for n in ENV_COUNTS:
        params = batched_params(n)
        entry = {"n_envs": n, "jax": {}, "numpy": None}
        shardings = ["none"]
        if n_dev > 1 and n % n_dev == 0:
            shardings = ["gspmd", "none"]
        ref = None
        for sh in shardings:
            call, info = build(params, n, K, sh, args.actions)
            info["sharding"], info["devices_used"] = sh, (n_dev if sh != "none" else 1)
            if ref is None:
                ref = info["result"]
            else:
                info["max_rel_diff_vs_sharded"] = max(rel_err(a, b) for a, b in zip(info["result"], ref))
            case = Case(f"jax[{sh}] n={n}", call, n * K, info)
            cases.append(case)
            entry["jax"][sh] = case
        npe = NumpyPeer(params, dtype=np.float32)

        def np_call(npe=npe, n=n):
            if args.actions == "hash":
                acts = hash_actions_np(seed_np, K, n, ENV.n_actions)
            else:
                acts = np.random.default_rng(seed_np).integers(0, ENV.n_actions, size=(K, n), dtype=np.int32)
            return npe.rollout(acts)

        np_out = np_call()
        if args.actions == "hash":
            entry["numpy_vs_jax_sums_rel_err"] = err = max(rel_err(a, b) for a, b in zip(np_out, ref))
            assert err < 1e-3, f"NumPy and JAX sums disagree at n={n} (rel err {err:.2e})"
        case = Case(f"numpy n={n}", np_call, n * K)
        cases.append(case)
        entry["numpy"] = case
        configs.append(entry)
        print(f"built n={n} [{time.perf_counter() - t_start:.1f} s]")
    run_interleaved(cases, rounds, min_sample)

    result["configs"] = []
    print()
    hdr = f"{'n_envs':>6} {'sharding':>9} {'JAX best':>10} {'JAX med':>10} {'NumPy best':>11} {'NumPy med':>10} " \
          f"{'ratio':>6} {'compile s':>9}"
    print(hdr)
    print("-" * len(hdr))
    for e in configs:
        nps = e["numpy"].summary()
        row = {"n_envs": e["n_envs"], "numpy": nps, "jax": {}}
        if "numpy_vs_jax_sums_rel_err" in e:
            row["numpy_vs_jax_sums_rel_err"] = e["numpy_vs_jax_sums_rel_err"]
        for sh, case in e["jax"].items():
            s = case.summary()
            if "max_rel_diff_vs_sharded" in case.info:
                s["max_rel_diff_vs_sharded"] = case.info["max_rel_diff_vs_sharded"]
            s["ratio_vs_numpy_best"] = s["steps_per_s_best"] / nps["steps_per_s_best"]
            s["ratio_vs_numpy_median"] = s["steps_per_s_median"] / nps["steps_per_s_median"]
            row["jax"][sh] = s
            print(f"{e['n_envs']:>6} {sh:>9} {fmt_rate(s['steps_per_s_best']):>10} "
                  f"{fmt_rate(s['steps_per_s_median']):>10} {fmt_rate(nps['steps_per_s_best']):>11} "
                  f"{fmt_rate(nps['steps_per_s_median']):>10} "
                  f"{s['ratio_vs_numpy_best']:>6.2f} {s['compile_s']:>9.2f}")
        headline = row["jax"].get("gspmd", row["jax"]["none"])
        row["headline_sharding"] = "gspmd" if "gspmd" in row["jax"] else "none"
        row["steps_per_s_jax"] = headline["steps_per_s_best"]
        row["steps_per_s_numpy"] = nps["steps_per_s_best"]
        row["ratio"] = headline["ratio_vs_numpy_best"]
        row["compile_s"] = headline["compile_s"]
        result["configs"].append(row)
    big = next(r for r in result["configs"] if r["n_envs"] == max(ENV_COUNTS))
    best_big = max(big["jax"].values(), key=lambda s: s["steps_per_s_best"])
    result["targets"] = {
        "steps_per_s_at_1000": TARGET_STEPS_PER_S, "ratio_vs_numpy": TARGET_RATIO,
        "measured_steps_per_s_at_1000_best_of_shardings": best_big["steps_per_s_best"],
        "measured_ratio_at_1000": best_big["ratio_vs_numpy_best"],
        "meets_steps_per_s": best_big["steps_per_s_best"] >= TARGET_STEPS_PER_S,
        "meets_ratio": best_big["ratio_vs_numpy_best"] >= TARGET_RATIO,
    }
    print(f"\ntargets at 1000 envs: >= {TARGET_STEPS_PER_S / 1e6:.0f}M steps/s: "
          f"{'MET' if result['targets']['meets_steps_per_s'] else 'NOT MET'} "
          f"({best_big['steps_per_s_best'] / 1e6:.2f}M); >= {TARGET_RATIO:.0f}x NumPy: "
          f"{'MET' if result['targets']['meets_ratio'] else 'NOT MET'} ({best_big['ratio_vs_numpy_best']:.2f}x)")
    ag = result["action_generation_s"][str(max(ENV_COUNTS))]
    print(f"action block alone at 1000 envs: hash {ag['hash'] * 1e3:.1f} ms, randint {ag['randint'] * 1e3:.1f} ms "
          f"(timed call: {big['jax'][big['headline_sharding']]['call_s_best'] * 1e3:.1f} ms)")

    result["machine"]["loadavg_end"] = list(os.getloadavg())
    result["wall_s"] = time.perf_counter() - t_start
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(result, indent=2, default=float) + "\n")
    print(f"\nwrote {out_path} [{result['wall_s']:.1f} s]")
    return result


if __name__ == "__main__":
    main(ARGS)
