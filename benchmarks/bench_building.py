"""The multi-device building env beside the SDOF structural env: env-steps/s alone and in TD3 training.

    python benchmarks/bench_building.py            # full (a few minutes)
    python benchmarks/bench_building.py --quick    # CI smoke (under 2 minutes on 2 cores)

Envs, each from the experiment the runner builds for its overrides (with ``agent=td3``), a delay of
``--delay`` control steps (5) in a line of ``d_max_steps = 20``, float32:

* ``sdof``: ``env=structural structure=paper_matched env.action=continuous`` (one actuator, 6
  observations) on ``ground_motion=default`` (``default_motion()``);
* ``building_3``: ``env=building env.building=ohtori_3story`` (3 devices; an accelerometer at every
  floor and the ground: 4 observations);
* ``building_20``: ``env=building env.building=ohtori_20story env.accelerometer_floors=[4,8,12,16,20]``
  (its 25 devices; accelerometers at floors 4, 8, 12, 16 and 20 and the ground: 6 observations).

A building trains on ``ground_motion=synthetic``; its params hold the config's first synthetic draw.
Every case here steps the motion its params hold (the training cases draw no fresh motion per
episode), so the cases differ only in the plant.

**Env alone** (as ``bench_env.py``): one AOT-compiled ``jit`` call resets N envs (each with its
own copy of the params) and runs a ``lax.scan`` of K steps of ``vmap(env.step)``, summing every
env's reward and observation so neither is dead code. The actions are pre-generated in the sense
of ``bench_env.py``: a counter-based integer hash of (step, env, device) mapped to [-1, 1], made
inside the call, here one step's (N, action_dim) block at a time (a whole (K, N, 25) block of
the 20-story would be 200 MB); their cost alone is timed and written (``action_generation_s``).
Where N divides by the host device count the env axis is also sharded over the devices (GSPMD),
beside the unsharded program. env-steps/s = N K / seconds.

**Training**: TD3 through the project's trainer (``make_batched``), the same settings for both
envs: actor and twin critics 64 x 64 (ReLU), batch 64, one update every 4 env steps, Adam 3e-4,
a replay of 100k transitions, one-step targets, ``--runs`` seeds vmapped over the host devices.
Each timed call is one compiled training chunk of one episode (``--train-episode-steps`` env
steps per run), compiled ahead of time (``jit(...).lower(...).compile()``, timed apart); the
first chunk (the random-action warm-up episode) is not timed, every later one learns.
env-steps/s = runs x episode steps / seconds.

Every case is timed in interleaved rounds (round-robin over the cases; best and median of the
rounds), since a shared machine's speed drifts: compare ratios from one run only. The JSON
(``benchmarks/results/bench_building.json``; ``_quick`` with ``--quick``) records its provenance.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time
from pathlib import Path

_HERE = Path(__file__).resolve().parent
if str(_HERE) not in sys.path:
    sys.path.insert(0, str(_HERE))

import harness  # noqa: E402  (these two import neither jax nor the package: XLA flags can still be set)
from _provenance import machine, provenance  # noqa: E402

DELAY_STEPS = 5
D_MAX_STEPS = 20
TWENTY_STORY_ACCELEROMETERS = (3, 7, 11, 15, 19)  # floors 4, 8, 12, 16, 20 counted from 1
ENV_NAMES = ("sdof", "building_3", "building_20")
TRAIN_ENV_NAMES = ("sdof", "building_20")


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="CI smoke: fewer steps, envs and rounds")
    ap.add_argument("--out", default=None, help="JSON path (default benchmarks/results/bench_building[_quick].json)")
    ap.add_argument("--devices", type=int, default=2, help="host devices (XLA_FLAGS device count)")
    ap.add_argument("--delay", type=int, default=DELAY_STEPS, help="delay [control steps] of every env")
    ap.add_argument("--env-counts", default=None, help="N for the env-alone cases (default 30,1000; quick 30,256)")
    ap.add_argument("--steps", type=int, default=None, help="steps K per env-alone call (default 2000; quick 500)")
    ap.add_argument("--rounds", type=int, default=None, help="interleaved rounds (default 5; quick 3)")
    ap.add_argument("--runs", type=int, default=None, help="training runs vmapped (default 4; quick 2)")
    ap.add_argument("--train-episode-steps", type=int, default=None,
                    help="env steps per training episode, one per timed chunk (default 1000; quick 400)")
    args = ap.parse_args(argv)
    args.env_counts = [int(n) for n in (args.env_counts or ("30,256" if args.quick else "30,1000")).split(",")]
    args.steps = args.steps or (500 if args.quick else 2000)
    args.rounds = args.rounds or (3 if args.quick else 5)
    args.runs = args.runs or (2 if args.quick else 4)
    args.train_episode_steps = args.train_episode_steps or (400 if args.quick else 1000)
    if not 0 <= args.delay <= D_MAX_STEPS:
        ap.error(f"--delay must be in [0, {D_MAX_STEPS}]")
    if args.train_episode_steps % 4 or args.train_episode_steps <= args.delay:
        ap.error("--train-episode-steps must be a multiple of 4 (an update every 4 steps) above the delay")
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

from jaxrl_delay.learn.trainer import make_batched  # noqa: E402

CONTROL_DT = 0.01  # s


# --------------------------------------------------------------------------------------------
# The envs
# --------------------------------------------------------------------------------------------

# The TD3 settings of both training cases (agent=td3 with these keys).
AGENT = {"hidden": [64, 64], "batch_size": 64, "train_every": 4, "updates_per_step": 1, "learning_rate": 3e-4,
         "buffer_transitions": 100_000, "learning_starts_slots": 1}
# A building trains on synthetic motions (its params hold the config's first draw) and needs a held-out
# record, scored only after training: Kobe, which ships with the package.
ENV_OVERRIDES = {
    "sdof": ["env=structural", "structure=paper_matched", "env.action=continuous", "ground_motion=default"],
    "building_3": ["env=building", "env.building=ohtori_3story", "ground_motion=synthetic", "env.records=[Kobe]"],
    "building_20": ["env=building", "env.building=ohtori_20story", "env.accelerometer_floors=[4,8,12,16,20]",
                    "ground_motion=synthetic", "env.records=[Kobe]"],
}
DESCRIPTIONS = {
    "sdof": "structural env, paper_matched SDOF, env.action=continuous",
    "building_3": "building env, ohtori_3story, 3 devices, accelerometers at every floor and the ground",
    "building_20": "building env, ohtori_20story, 25 devices, accelerometers at floors 4, 8, 12, 16, 20 and the ground",
}


def case_experiment(name: str, episode_steps: int, delay_steps: int, runs: int = 1, episodes: int = 1):
    """The experiment the runner builds for one of :data:`ENV_NAMES`, with TD3."""
    return harness.experiment([
        *ENV_OVERRIDES[name], "agent=td3", "methods=one_step", *(f"agent.{k}={v}" for k, v in AGENT.items()),
        f"env.episode_steps={episode_steps}", f"env.d_max_steps={D_MAX_STEPS}",
        f"grid.delays=[{delay_steps * CONTROL_DT:g}]", f"grid.seeds=[{','.join(map(str, range(runs)))}]",
        f"train.slots={episodes}", "eval.records=[]"])


def make_case_env(name: str, episode_steps: int, delay_steps: int):
    """``(env, params, description)`` of one of :data:`ENV_NAMES`: the first run's env and params."""
    exp = case_experiment(name, episode_steps, delay_steps)
    return exp.train_spec.env, jax.tree.map(lambda x: x[0], exp.run_params.env), DESCRIPTIONS[name]


def action_dim(env) -> int:
    return int(env.action_dim)


_H1, _H2 = 0x7FEB352D, 0x846CA68B  # an integer-mixing hash (xor-shift-multiply, 32 bit)


def hashed_actions(t, n_envs: int, dim: int):
    """(n_envs, dim) float32 in [-1, 1) from a hash of (step t, env, device)."""
    i = (t.astype(jnp.uint32) * jnp.uint32(n_envs * dim)
         + jnp.arange(n_envs * dim, dtype=jnp.uint32).reshape(n_envs, dim))
    x = (i ^ (i >> 16)) * jnp.uint32(_H1)
    x = (x ^ (x >> 15)) * jnp.uint32(_H2)
    x = x ^ (x >> 16)
    return (x >> 8).astype(jnp.float32) * (2.0 / (1 << 24)) - 1.0


def env_rollout(env, steps: int):
    """``params -> (reward sums (N,), observation sums (N, obs))`` over ``steps`` steps from reset."""
    dim = action_dim(env)

    def rollout(params):
        n = jax.tree.leaves(params)[0].shape[0]
        key = jax.random.key(0)
        _, state = jax.vmap(env.reset, in_axes=(None, 0))(key, params)
        step = jax.vmap(env.step, in_axes=(None, 0, 0, 0))

        def body(carry, t):
            state, reward_sum, obs_sum = carry
            obs, state, reward, _, _, _ = step(key, state, hashed_actions(t, n, dim), params)
            return (state, reward_sum + reward, obs_sum + obs), None

        init = (state, jnp.zeros((n,), jnp.float32), jnp.zeros((n, env.observation_size), jnp.float32))
        (_, reward_sum, obs_sum), _ = lax.scan(body, init, jnp.arange(steps))
        return reward_sum, obs_sum

    return rollout


def actions_only(steps: int, n: int, dim: int):
    def generate(seed):
        def body(total, t):
            return total + hashed_actions(t + seed, n, dim).sum(), None

        return lax.scan(body, jnp.float32(0), jnp.arange(steps))[0]

    return generate


def copies(params, n: int):
    """``params`` with a leading axis of ``n`` envs, each its own copy of every array."""
    return jax.tree.map(lambda x: jnp.array(np.broadcast_to(np.asarray(x), (n,) + x.shape)), params)


def compile_env_case(env, params, steps: int, sharding: str):
    fn = env_rollout(env, steps)
    if sharding == "none":
        jitted, args = jax.jit(fn), params
    else:
        mesh = Mesh(np.array(jax.devices()), ("e",))
        shard = jax.tree.map(lambda x: NamedSharding(mesh, P("e") if x.ndim else P()), params)
        args = jax.device_put(params, shard)
        jitted = jax.jit(fn, in_shardings=(shard,), out_shardings=NamedSharding(mesh, P("e")))
    t0 = time.perf_counter()
    compiled = jitted.lower(args).compile()
    compile_s = time.perf_counter() - t0
    call = lambda: jax.block_until_ready(compiled(args))  # noqa: E731
    t0 = time.perf_counter()
    reward_sum, obs_sum = call()
    first_call_s = time.perf_counter() - t0
    if not (np.all(np.isfinite(np.asarray(reward_sum))) and np.all(np.isfinite(np.asarray(obs_sum)))):
        raise RuntimeError("the env rollout produced non-finite values")
    return call, {"compile_s": compile_s, "first_call_s": first_call_s}


# --------------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------------



class TrainingCase:
    """One env's TD3 training program over ``runs`` seeds; each call trains one more episode."""

    def __init__(self, name: str, runs: int, episode_steps: int, delay_steps: int, episodes: int):
        exp = case_experiment(name, episode_steps, delay_steps, runs, episodes)
        # Every episode on the run params' motion, as the env-alone cases (no fresh draw per episode).
        self.spec = dataclasses.replace(exp.train_spec, episode_params=None)
        self.runs, self.description = exp.run_params, DESCRIPTIONS[name]
        init, chunk = make_batched(self.spec)
        self.states = init(self.runs)
        t0 = time.perf_counter()
        self.compiled = chunk.jitted.lower(self.states, self.runs, 0, 1, jnp.int32(1)).compile()
        self.compile_s = time.perf_counter() - t0
        self.episode, self.losses = 0, []
        self.work = runs * episode_steps
        t0 = time.perf_counter()
        self()  # the random-action warm-up episode: not timed
        self.warmup_s = time.perf_counter() - t0

    def __call__(self):
        self.states, metrics = self.compiled(self.states, self.runs, self.episode, jnp.int32(1))
        jax.block_until_ready(self.states)
        if self.episode >= AGENT["learning_starts_slots"]:
            self.losses.append(np.asarray(metrics["loss"]))
        self.episode += 1


# --------------------------------------------------------------------------------------------
# Timing
# --------------------------------------------------------------------------------------------

class Case:
    def __init__(self, group: str, env: str, call, work: int, info: dict, calls_per_round: int = 1):
        self.group, self.env, self.call, self.work, self.info = group, env, call, work, info
        self.calls_per_round, self.samples = calls_per_round, []

    def sample(self):
        t0 = time.perf_counter()
        for _ in range(self.calls_per_round):
            self.call()
        self.samples.append((time.perf_counter() - t0) / self.calls_per_round)

    def summary(self) -> dict:
        best, median = min(self.samples), statistics.median(self.samples)
        return {"steps_per_s_best": self.work / best, "steps_per_s_median": self.work / median,
                "call_s_best": best, "call_s_median": median, "rounds": len(self.samples),
                "calls_per_round": self.calls_per_round, **self.info}


def calls_for(call, min_sample_s: float) -> int:
    t0 = time.perf_counter()
    call()
    return max(1, int(np.ceil(min_sample_s / max(time.perf_counter() - t0, 1e-9))))


def rate(r: float) -> str:
    return f"{r / 1e6:.2f}M" if r >= 1e6 else f"{r / 1e3:.1f}k"


def main(args) -> dict:
    t_start = time.perf_counter()
    name = "bench_building_quick.json" if args.quick else "bench_building.json"
    out_path = Path(args.out) if args.out else _HERE / "results" / name
    n_devices = len(jax.devices())
    result = {"benchmark": "bench_building", "provenance": provenance(), "mode": "quick" if args.quick else "full",
              "machine": machine()}
    result["settings"] = {
        "motion": "default_motion() (synthetic, dt 0.005 s)", "control_dt_s": CONTROL_DT,
        "delay_steps": args.delay, "d_max_steps": D_MAX_STEPS, "dtype": "float32",
        "env_alone": {"n_envs": args.env_counts, "steps_per_call": args.steps,
                      "timed_call_includes": "reset, K-step lax.scan of vmap(env.step) with hashed actions made "
                                             "per step, per-env reward and observation sums; not: compile"},
        "training": {"learner": "td3", **AGENT,
                     "runs": args.runs, "episode_steps": args.train_episode_steps,
                     "timed_call": "one compiled training chunk of one learning episode per run"},
        "rounds": args.rounds,
    }
    print(f"bench_building ({result['mode']}): {n_devices} devices, delay {args.delay} steps; "
          f"env alone N={args.env_counts}, K={args.steps}; TD3 {args.runs} runs x {args.train_episode_steps} steps",
          flush=True)

    min_sample_s = 0.05 if args.quick else 0.2
    cases, descriptions, action_cost = [], {}, {}
    for env_name in ENV_NAMES:
        env, params, descriptions[env_name] = make_case_env(env_name, args.steps, args.delay)
        for n in args.env_counts:
            batched = copies(params, n)
            for sharding in (["gspmd"] if n % n_devices == 0 and n_devices > 1 else []) + ["none"]:
                call, info = compile_env_case(env, batched, args.steps, sharding)
                info.update(sharding=sharding, n_envs=n, action_dim=action_dim(env),
                            observation_size=int(env.observation_size))
                cases.append(Case("env", env_name, call, n * args.steps, info, calls_for(call, min_sample_s)))
            generate = jax.jit(actions_only(args.steps, n, action_dim(env)))
            jax.block_until_ready(generate(0))
            t0 = time.perf_counter()
            jax.block_until_ready(generate(1))
            action_cost[f"{env_name} n={n}"] = time.perf_counter() - t0
        print(f"compiled env-alone cases of {env_name} [{time.perf_counter() - t_start:.0f} s]", flush=True)
    result["action_generation_s"] = action_cost

    for env_name in TRAIN_ENV_NAMES:
        training = TrainingCase(env_name, args.runs, args.train_episode_steps, args.delay, args.rounds + 1)
        info = {"compile_s": training.compile_s, "warmup_episode_s": training.warmup_s, "runs": args.runs,
                "episode_steps": args.train_episode_steps}
        case = Case("train", env_name, training, training.work, info)
        case.training = training
        cases.append(case)
        print(f"compiled TD3 training on {env_name} ({training.compile_s:.1f} s) "
              f"[{time.perf_counter() - t_start:.0f} s]", flush=True)

    for _ in range(args.rounds):
        for case in cases:
            case.sample()

    result["descriptions"] = descriptions
    result["env_alone"], result["training"] = [], []
    print()
    header = f"{'group':<6} {'env':<12} {'N/runs':>6} {'sharding':>8} {'best':>9} {'median':>9} {'compile s':>9}"
    print(header + "\n" + "-" * len(header))
    for case in cases:
        s = case.summary()
        s["env"] = case.env
        if case.group == "train":
            losses = np.concatenate([loss.ravel() for loss in case.training.losses])
            s["finite_losses"] = bool(np.all(np.isfinite(losses)))
            if not s["finite_losses"]:
                raise RuntimeError(f"NaN in the TD3 losses on {case.env}")
            result["training"].append(s)
            count, sharding = s["runs"], "runs"
        else:
            result["env_alone"].append(s)
            count, sharding = s["n_envs"], s["sharding"]
        print(f"{case.group:<6} {case.env:<12} {count:>6} {sharding:>8} {rate(s['steps_per_s_best']):>9} "
              f"{rate(s['steps_per_s_median']):>9} {s['compile_s']:>9.2f}")

    def best(group_rows, env_name, **match):
        rows = [r for r in group_rows if r["env"] == env_name and all(r.get(k) == v for k, v in match.items())]
        return max(r["steps_per_s_best"] for r in rows) if rows else float("nan")

    largest = max(args.env_counts)
    result["ratios"] = {
        f"env_alone_{name}_over_sdof_n{largest}": best(result["env_alone"], name, n_envs=largest)
        / best(result["env_alone"], "sdof", n_envs=largest) for name in ("building_3", "building_20")}
    result["ratios"]["training_building_20_over_sdof"] = best(result["training"], "building_20") \
        / best(result["training"], "sdof")
    print("\nratios (best of rounds, best sharding): "
          + ", ".join(f"{k} {v:.3f}" for k, v in result["ratios"].items()))
    result["machine"]["loadavg_end"] = list(os.getloadavg())
    result["wall_s"] = time.perf_counter() - t_start
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=2, default=float) + "\n")
    tmp.replace(out_path)
    print(f"wrote {out_path} [{result['wall_s']:.0f} s]")
    return result


if __name__ == "__main__":
    main(ARGS)
