"""Training throughput: env-steps/s of the JAX DQN trainer with learning, beside SB3's DQN.

What is timed: whole training episodes of ``train.make_batched`` (jit + shard_map over the host
devices + vmap over runs), one jitted call per episode, after the program is compiled (AOT,
timed separately) and warmed up. Every timed episode learns (``train_every = 4``, one update of
batch 50 per round, MLP 6-40-40-11, Adam); the first episode of a run, which only collects
(learning starts after one episode), is timed on its own as ``collect_episode_s``.
env-steps/s = real runs x episode steps / wall seconds (padding runs added to fill the
devices are not counted). The run counts are timed round-robin, one episode each per round,
because this machine's speed drifts 2-3x over an hour; best and median of the rounds.

Runs: preset ``paper_matched`` with ``default_motion()``, delays cycling 0 / 5 / 10 s, methods
alternating one-step and the paper's filtered target (``response_filter.build_filter`` per
delay, ``targets.filtered(..., "after_cut", scale="sum")``), seeds 0, 1, 2, ...;
``EnvConfig(episode_steps=6000, d_max_steps=1000)``; ``DQNConfig()`` defaults (buffer 60000
transitions = 10 episodes, target sync every episode, Huber loss, gradient clipping 10).

Beside it, in the same process: Stable-Baselines3's DQN on the same environment (delay 5 s)
through ``jaxrl_delay.envs.gym_adapter``, with matched settings (MLP 40-40, batch 50, train_freq 4,
gradient_steps 1, buffer 60000, learning_starts and target_update_interval one episode,
Adam 1e-3, Huber, max_grad_norm 10), torch on 1 thread. After a warm-up (one collecting
episode plus 2000 learning steps), a fixed number of learning steps is timed.

Also: a reference trainer written in this file with the structure the trainer had before its
fast path (sample + ``dqn.update`` per update, target net evaluated per batch; see
benchmarks/README.md), timed round-robin with the others at 30 runs (``--no-reference`` to
skip), and a check that the trainer's update equals ``dqn.update`` on the same batch.

Usage:
    python benchmarks/bench_train.py                  # full (~3-4 min)
    python benchmarks/bench_train.py --quick          # smoke, < 90 s: 1000-step episodes, 1 and 30 runs
    python benchmarks/bench_train.py --skip-sb3       # without Stable-Baselines3
    # --out PATH (default benchmarks/results/bench_train.json, bench_train_quick.json with --quick)
    # --devices N (default 2), --runs 1,6,30,120, --rounds R, --sb3-steps N, --xla-flags "..."
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import statistics
import sys
import time
from pathlib import Path

RUN_COUNTS = (1, 6, 30, 120)
EPISODE_STEPS = 6000
D_MAX_STEPS = 1000
DELAYS_S = (0.0, 5.0, 10.0)
SB3_DELAY_S = 5.0
TARGET_STEPS_PER_S = 250e3  # at 30 runs
TARGET_SB3_RATIO = 150.0
QUICK = dict(episode_steps=1000, d_max_steps=200, delays_s=(0.0, 0.5, 1.0), runs=(1, 30), rounds=2, sb3_steps=3000)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke run, < 90 s: 1000-step episodes, 1 and 30 runs")
    ap.add_argument("--skip-sb3", action="store_true", help="do not run Stable-Baselines3")
    ap.add_argument("--no-reference", action="store_true", help="do not time the reference (pre-fast-path) trainer")
    ap.add_argument("--out", default=None, help="JSON path (default benchmarks/results/bench_train[_quick].json)")
    ap.add_argument("--devices", type=int, default=2, help="host devices (XLA_FLAGS device count), default 2")
    ap.add_argument("--runs", default=None, help="comma-separated run counts (default 1,6,30,120; quick 1,30)")
    ap.add_argument("--rounds", type=int, default=None, help="timed episodes per run count (default 3, quick 2)")
    ap.add_argument("--sb3-steps", type=int, default=None, help="timed SB3 env steps (default 20000, quick 3000)")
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
    args.rounds = args.rounds or (QUICK["rounds"] if q else 3)
    args.sb3_steps = args.sb3_steps or (QUICK["sb3_steps"] if q else 20000)
    args.reference = not (args.no_reference or q) and 30 in args.run_counts
    return args


def configure_xla(devices: int, extra: str) -> None:
    """Ask XLA:CPU for ``devices`` host devices (plus ``extra`` flags). Must run before jax is imported."""
    if "jax" in sys.modules:
        raise RuntimeError("configure_xla must run before jax is imported")
    flags = re.sub(r"--xla_force_host_platform_device_count=\S+", "", os.environ.get("XLA_FLAGS", ""))
    parts = (flags.strip(), f"--xla_force_host_platform_device_count={devices}", extra.strip())
    os.environ["XLA_FLAGS"] = " ".join(f for f in parts if f)
    os.environ.setdefault("JAX_PLATFORMS", "cpu")


if __name__ == "__main__":
    ARGS = parse_args()
    configure_xla(ARGS.devices, ARGS.xla_flags)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxrl_delay.envs import response_filter  # noqa: E402
from jaxrl_delay.envs.structural import EnvConfig, make_env, make_params, stack_params  # noqa: E402
from jaxrl_delay.learn import dqn, replay, targets  # noqa: E402
from jaxrl_delay.learn import trainer as train  # noqa: E402
from jaxrl_delay.physics.ground_motion import default_motion  # noqa: E402
from jaxrl_delay.physics.structure import preset  # noqa: E402

STRUCTURE = preset("paper_matched")


def maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def device_memory() -> list | None:
    stats = []
    for d in jax.local_devices():
        try:
            s = d.memory_stats()
        except Exception:  # pragma: no cover - backend without it
            s = None
        if s:
            stats.append({k: s[k] for k in ("bytes_in_use", "peak_bytes_in_use", "bytes_limit") if k in s})
    return stats or None


# --------------------------------------------------------------------------------------------
# Set-up: the runs
# --------------------------------------------------------------------------------------------


class Setup:
    """Env, per-delay EnvParams and target specs (built once, shared by every run count)."""

    def __init__(self, args):
        self.config = EnvConfig(episode_steps=args.episode_steps, d_max_steps=args.d_max_steps)
        self.env = make_env(STRUCTURE, self.config)
        self.motion = default_motion()
        self.delays_s = args.delays_s
        self.params = {d: make_params(STRUCTURE, self.motion, self.config, delay_s=d) for d in self.delays_s}
        filters = {d: response_filter.build_filter(self.env, self.params[d]) for d in self.delays_s}
        self.filter_lengths = {d: f.length for d, f in filters.items()}
        l_max = max(self.filter_lengths.values())
        self.l_max = l_max
        self.specs = {}
        for d, f in filters.items():
            self.specs[(d, "one_step")] = targets.one_step(0.99, l_max)
            self.specs[(d, "filtered")] = targets.filtered(
                f.weights, l_max, "after_cut", after_cut_value=f.after_cut_value, scale="sum"
            )
        # The replay holds 10 episodes (60000 transitions at 6000 steps, the default), also in --quick.
        self.agent = dqn.DQNConfig(buffer_transitions=10 * args.episode_steps)
        self.spec = train.TrainSpec(env=self.env, agent=self.agent, n_episodes=100)

    def runs(self, n: int):
        """RunParams for runs 0..n-1: delay i % 3, method one-step / filtered alternating, seed i."""
        keys = [(self.delays_s[i % len(self.delays_s)], ("one_step", "filtered")[i % 2]) for i in range(n)]
        runs = train.RunParams(
            env=stack_params([self.params[d] for d, _ in keys]),
            target=targets.stack([self.specs[k] for k in keys]),
            seed=jnp.arange(n, dtype=jnp.uint32),
        )
        return runs, keys


# --------------------------------------------------------------------------------------------
# The reference trainer: the structure train.py had before its fast path
# --------------------------------------------------------------------------------------------


def make_reference_train(spec: train.TrainSpec):
    """One run's ``train_chunk`` as the trainer ran it before the fast path (same init).

    Per update: ``replay.sample`` (its own key split), ``dqn.update`` (the online net on the
    batch, the target net on the batch's bootstrap states, optax chain on the params tree);
    the updates of a round are applied only after learning starts (a select per round).
    """
    env, cfg = spec.env, spec.agent
    network = spec.network
    optimizer = dqn.make_optimizer(cfg)
    steps = env.episode_steps
    rounds = steps // cfg.train_every

    def train_round(learner, key, buf):
        def one(learner, k):
            batch = replay.sample(buf, k, cfg.batch_size)
            learner, loss, q = dqn.update(learner, batch, network, optimizer, cfg)
            return learner, (loss, q)

        learner, (loss, q) = jax.lax.scan(one, learner, jax.random.split(key, cfg.updates_per_step))
        return learner, jnp.mean(loss), jnp.mean(q)

    def episode(state, run, index):
        eps = dqn.epsilon(cfg, index, spec.n_episodes)
        uniform = jax.random.uniform(train.run_key(run.seed, index, 1), (rounds, cfg.train_every))
        random_actions = jax.random.randint(
            train.run_key(run.seed, index, 2), (rounds, cfg.train_every), 0, env.n_actions
        )
        sample_key = train.run_key(run.seed, index, 3)
        learning = index >= cfg.learning_starts_episodes
        obs0, env_state = env.reset(None, run.env)

        def round_body(carry, xs):
            env_state, obs, learner = carry
            u_block, a_block, r = xs

            def step_body(c, x):
                env_state, obs = c
                u, random_action = x
                action = dqn.epsilon_greedy(network.apply(learner.params, obs), eps, u, random_action)
                next_obs, env_state, reward, _, _, info = env.step(None, env_state, action, run.env)
                return (env_state, next_obs), (obs, action, reward, env.peak_summary(info, run.env))

            (env_state, obs), out = jax.lax.scan(step_body, (env_state, obs), (u_block, a_block))
            trained, loss, q = train_round(learner, jax.random.fold_in(sample_key, r), state.replay)
            learner = jax.tree.map(lambda new, old: jnp.where(learning, new, old), trained, learner)
            return (env_state, obs, learner), (out, loss, q)

        (env_state, last_obs, learner), (out, loss, q) = jax.lax.scan(
            round_body, (env_state, obs0, state.learner), (uniform, random_actions, jnp.arange(rounds))
        )
        obs, actions, rewards, summary = jax.tree.map(lambda x: x.reshape((steps,) + x.shape[2:]), out)
        obs = jnp.concatenate([obs, last_obs[None]], axis=0)
        partial, boot_index, boot_weight = targets.episode_targets(rewards, run.target, False)
        new_replay = replay.add_episode(state.replay, obs, actions, partial, boot_index, boot_weight)
        sync = (index + 1) % cfg.target_period_episodes == 0
        learner = learner.replace(
            target_params=jax.lax.cond(sync, lambda: learner.params, lambda: learner.target_params)
        )
        metrics = {"return": rewards.sum(), "loss": jnp.where(learning, loss.mean(), jnp.nan)}
        return train.RunState(learner=learner, replay=new_replay), metrics

    def train_chunk(state, run, first_episode, n_episodes: int):
        return jax.lax.scan(lambda s, i: episode(s, run, first_episode + i), state, jnp.arange(n_episodes))

    return train_chunk


def batched_chunk(train_chunk, devices):
    """jit(shard_map(vmap(train_chunk))) for n_episodes = 1, as train.make_batched builds it."""
    from jax.sharding import Mesh
    from jax.sharding import PartitionSpec as P

    mesh = Mesh(np.array(devices), ("runs",))

    def chunk(states, runs, first_episode):
        body = lambda st, rn, first: jax.vmap(train_chunk, in_axes=(0, 0, None, None))(st, rn, first, 1)  # noqa: E731
        return jax.shard_map(body, mesh=mesh, in_specs=(P("runs"), P("runs"), P()), out_specs=P("runs"),
                             check_vma=False)(states, runs, first_episode)

    return jax.jit(chunk, donate_argnums=0)


# --------------------------------------------------------------------------------------------
# Cases: one compiled program and its state per (trainer, run count)
# --------------------------------------------------------------------------------------------


class Case:
    def __init__(self, name: str, setup: Setup, n: int, reference: bool = False):
        self.name, self.n = name, n
        n_dev = len(jax.local_devices())
        runs, self.keys = setup.runs(n)
        self.runs, _ = train.pad_runs(runs, n_dev)
        self.n_padded = int(jax.tree.leaves(self.runs)[0].shape[0])
        self.steps = setup.env.episode_steps
        self.updates = (self.steps // setup.agent.train_every) * setup.agent.updates_per_step
        init, _ = train.make_batched(setup.spec)
        if reference:
            chunk = batched_chunk(make_reference_train(setup.spec), jax.local_devices())
            lower = lambda st: chunk.lower(st, self.runs, 0)  # noqa: E731
        else:
            _, chunk = train.make_batched(setup.spec)
            lower = lambda st: chunk.lower(st, self.runs, 0, 1)  # noqa: E731
        t0 = time.perf_counter()
        self.states = init(self.runs)
        jax.block_until_ready(self.states)
        self.init_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        self.compiled = lower(self.states).compile()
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
        self.states, self.metrics = self.compiled(self.states, self.runs, self.episode)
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
# Checks
# --------------------------------------------------------------------------------------------


def check_update_matches_reference(setup: Setup) -> dict:
    """The trainer's update (fast path) against ``dqn.update`` on the same batch, for one run
    after two short episodes: every learner leaf (params, Adam moments, count) must agree to
    float rounding. Both ways of evaluating the target net are checked: precomputed for the
    whole replay (a small replay) and per batch (a replay much larger than an episode samples)."""
    config = EnvConfig(episode_steps=500, d_max_steps=setup.config.d_max_steps)
    env = make_env(STRUCTURE, config)
    run = train.RunParams(env=make_params(STRUCTURE, setup.motion, config, delay_s=0.5),
                          target=targets.n_step(3, 0.99, 8), seed=jnp.uint32(7))
    out = {}
    for name, buffer in (("precomputed", 1500), ("per_batch", 20000)):
        agent = dqn.DQNConfig(buffer_transitions=buffer)
        spec = train.TrainSpec(env=env, agent=agent, n_episodes=10)
        init, chunk = train.make_train(spec)
        state, _ = jax.jit(chunk, static_argnums=3)(jax.jit(init)(run), run, 0, 2)
        index = replay.draw_transitions(state.replay, jax.random.PRNGKey(11), (agent.batch_size,))
        fast, fast_loss, fast_q = jax.jit(chunk.check_step)(state.learner, state.replay, index)
        net, opt = spec.network, dqn.make_optimizer(agent)
        ref, ref_loss, ref_q = jax.jit(lambda l, b: dqn.update(l, b, net, opt, agent))(  # noqa: E741
            state.learner, replay.batch_at(state.replay, index)
        )
        diff = max(float(jnp.max(jnp.abs(a - b))) for a, b in zip(jax.tree.leaves(fast), jax.tree.leaves(ref)))
        step = max(float(jnp.max(jnp.abs(a - b)))
                   for a, b in zip(jax.tree.leaves(fast.params), jax.tree.leaves(state.learner.params)))
        res = {"max_abs_diff": diff, "param_step": step, "loss": [float(fast_loss), float(ref_loss)],
               "q_mean": [float(fast_q), float(ref_q)]}
        ok = diff <= 1e-6 and abs(float(fast_loss) - float(ref_loss)) <= 1e-5 * max(1.0, abs(float(ref_loss)))
        if not ok or step == 0.0:
            raise AssertionError(f"fast update != dqn.update ({name}): {res}")
        out[name] = res
    out["max_abs_diff"] = max(v["max_abs_diff"] for v in out.values())
    out["ok"] = True
    return out


# --------------------------------------------------------------------------------------------
# Stable-Baselines3
# --------------------------------------------------------------------------------------------


def bench_sb3(setup: Setup, delay_s: float, steps: int) -> dict:
    try:
        import torch
        from stable_baselines3 import DQN
    except ImportError as err:
        return {"skipped": f"stable-baselines3/torch not installed ({err}); pip install -e .[sb3]"}
    from jaxrl_delay.envs.gym_adapter import make_gym_env

    torch.set_num_threads(1)
    episode = setup.env.episode_steps
    genv = make_gym_env(setup.env, setup.params[delay_s])
    agent = setup.agent
    model = DQN(
        "MlpPolicy", genv, learning_rate=agent.learning_rate, buffer_size=agent.buffer_transitions,
        learning_starts=episode, batch_size=agent.batch_size, gamma=agent.gamma, train_freq=agent.train_every,
        gradient_steps=agent.updates_per_step, target_update_interval=episode,
        exploration_fraction=agent.epsilon_decay_fraction, exploration_initial_eps=agent.epsilon_start,
        exploration_final_eps=agent.epsilon_end, max_grad_norm=agent.max_grad_norm,
        policy_kwargs=dict(net_arch=list(agent.hidden)), device="cpu", seed=0, verbose=0,
    )
    warm = 2000
    t0 = time.perf_counter()
    model.learn(total_timesteps=episode + warm)
    warm_s = time.perf_counter() - t0
    c0, t0 = time.process_time(), time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {
        "env_steps_per_s": steps / wall,
        "timed_steps": steps,
        "wall_s": wall,
        "cpu_s": cpu,
        "warmup_s": warm_s,
        "warmup_steps": episode + warm,
        "delay_s": delay_s,
        "torch_threads": torch.get_num_threads(),
        "versions": {"torch": torch.__version__, "stable_baselines3": __import__("stable_baselines3").__version__,
                     "gymnasium": __import__("gymnasium").__version__},
        "settings": "MlpPolicy net_arch=[40, 40], batch 50, train_freq 4, gradient_steps 1, buffer 60000, "
                    "learning_starts = target_update_interval = one episode, Adam lr 1e-3, Huber, "
                    "max_grad_norm 10",
    }


# --------------------------------------------------------------------------------------------
# Main
# --------------------------------------------------------------------------------------------


def machine_info() -> dict:
    model = ""
    try:
        with open("/proc/cpuinfo") as fh:
            model = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), "")
    except OSError:
        pass
    import jaxlib

    return {
        "cpu_count": os.cpu_count(),
        "cpu_model": model,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "numpy": np.__version__,
        "backend": jax.default_backend(),
        "devices": [str(d) for d in jax.devices()],
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "loadavg_start": list(os.getloadavg()),
    }


def fmt(r: float) -> str:
    return f"{r / 1e3:8.1f}k" if r >= 1e3 else f"{r:8.1f} "


def main(args) -> dict:
    t_start = time.perf_counter()
    name = "bench_train_quick.json" if args.quick else "bench_train.json"
    out_path = Path(args.out) if args.out else Path(__file__).resolve().parent / "results" / name
    result = {"machine": machine_info(), "settings": {
        "quick": args.quick, "episode_steps": args.episode_steps, "d_max_steps": args.d_max_steps,
        "delays_s": list(args.delays_s), "run_counts": list(args.run_counts), "rounds": args.rounds,
        "agent": dqn.DQNConfig().__dict__, "structure": "paper_matched", "motion": "default_motion()",
    }}
    setup = Setup(args)
    result["settings"]["filter_lengths"] = {str(k): v for k, v in setup.filter_lengths.items()}
    result["settings"]["l_max"] = setup.l_max
    result["settings"]["agent"]["hidden"] = list(setup.agent.hidden)
    print(f"devices {len(jax.local_devices())}, XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}, "
          f"episode {args.episode_steps} steps, filter lengths {setup.filter_lengths}", flush=True)

    t0 = time.perf_counter()
    result["check_update"] = check_update_matches_reference(setup)
    print(f"check: fast update == dqn.update to {result['check_update']['max_abs_diff']:.1e} "
          f"({time.perf_counter() - t0:.1f} s)", flush=True)

    cases = []
    rss0 = maxrss_mb()
    for n in args.run_counts:
        cases.append(Case(f"jax_{n}", setup, n))
        c = cases[-1]
        print(f"  {c.name}: compile {c.compile_s:.1f} s, collect episode {c.collect_s:.2f} s, "
              f"first learning episode {c.warmup_s:.2f} s, maxrss {c.maxrss_mb:.0f} MB", flush=True)
    if args.reference:
        cases.append(Case("reference_30", setup, 30, reference=True))
        c = cases[-1]
        print(f"  {c.name}: compile {c.compile_s:.1f} s, first learning episode {c.warmup_s:.2f} s", flush=True)
    for _ in range(args.rounds):
        for c in cases:
            c.sample()
    result["jax"] = {c.name: c.summary() for c in cases}
    result["memory"] = {"maxrss_mb_before_cases": rss0, "maxrss_mb_after_jax": maxrss_mb(),
                        "device_memory_stats": device_memory()}

    if args.skip_sb3:
        result["sb3"] = {"skipped": "--skip-sb3"}
    else:
        print(f"SB3 DQN: warm-up {args.episode_steps + 2000} steps, then {args.sb3_steps} timed steps ...", flush=True)
        result["sb3"] = bench_sb3(setup, args.sb3_delay_s, args.sb3_steps)
    result["memory"]["maxrss_mb_end"] = maxrss_mb()

    sb3_rate = result["sb3"].get("env_steps_per_s")
    print(f"\n{'case':>14s} {'env-steps/s best':>17s} {'median':>10s} {'updates/s':>10s} {'compile':>8s} "
          f"{'cpu util':>8s}" + ("  x SB3" if sb3_rate else ""))
    for c in cases:
        s = result["jax"][c.name]
        ratio = f"  {s['env_steps_per_s_best'] / sb3_rate:6.0f}x" if sb3_rate else ""
        print(f"{c.name:>14s} {fmt(s['env_steps_per_s_best']):>17s} {fmt(s['env_steps_per_s_median']):>10s} "
              f"{fmt(s['updates_per_s_best']):>10s} {s['compile_s']:7.1f}s {s['cpu_utilisation']:8.2f}{ratio}")
    if sb3_rate:
        result["sb3"]["ratio_jax_over_sb3"] = {c.name: result["jax"][c.name]["env_steps_per_s_best"] / sb3_rate
                                               for c in cases}
        print(f"{'sb3_dqn':>14s} {fmt(sb3_rate):>17s}   (1 env, torch {result['sb3']['torch_threads']} thread)")
    if "jax_30" in result["jax"] and "reference_30" in result["jax"]:
        best = {k: v["env_steps_per_s_best"] for k, v in result["jax"].items()}
        speedup = best["jax_30"] / best["reference_30"]
        result["speedup_over_reference_30"] = speedup
        print(f"fast path / reference trainer at 30 runs: {speedup:.2f}x")
    print(f"peak RSS {result['memory']['maxrss_mb_end']:.0f} MB; device memory stats: "
          f"{result['memory']['device_memory_stats']}")

    targets_met = {}
    if "jax_30" in result["jax"] and not args.quick:
        r30 = result["jax"]["jax_30"]["env_steps_per_s_best"]
        targets_met["env_steps_per_s_30_runs >= 250k"] = r30 >= TARGET_STEPS_PER_S
        if sb3_rate:
            targets_met["jax_30 / sb3 >= 150"] = r30 / sb3_rate >= TARGET_SB3_RATIO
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
