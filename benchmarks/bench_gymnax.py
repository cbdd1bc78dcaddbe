"""Delayed CartPole-v1: this trainer (30 vmapped runs) against SB3 DQN on gymnasium, side by side.

    python benchmarks/bench_gymnax.py                 # ~6 min: 30 runs x 50k timed steps, SB3 20k timed steps
    python benchmarks/bench_gymnax.py --quick         # smoke (~1 min)

Both learners train with the settings of ``experiment=classic_control`` (AD-DQN's: 2 x 40 MLP,
batch 128, replay 10k, Adam 2.5e-4, gamma 0.99, an update every 5 env steps, target sync every
500, learning from 10k steps, epsilon 1 -> 0.05 over 40 % of training), on CartPole-v1 with the
same action delay (``--delay``, default 5 steps):

* **this trainer**: ``jd.DelayedAction(gymnax CartPole-v1)``, one-step DQN, 30 seeds vmapped in one
  program over the two host devices, 500-step segments. After a compiled warm-up past the learning
  start, ``--steps`` env steps per run are timed; env-steps/s counts every run's steps.
* **SB3**: ``stable_baselines3.DQN`` on gymnasium's ``CartPole-v1`` inside a gymnasium wrapper that
  applies the action chosen ``delay`` steps earlier (noop 0 first, cleared at reset: the same rule
  as ``DelayedAction``), one env (SB3's DummyVecEnv + Monitor), torch on 1 thread, device cpu. This
  is the setup an SB3 user writes. Its loss is SB3's Huber (the trainer's is squared): the same
  cost. After ``learn(10k)`` (the learning start), ``--sb3-steps`` learning steps are timed.

Env alone, without a learner: gymnax CartPole-v1 unwrapped and wrapped (30 envs vmapped, random
actions, gymnax's auto-reset), and gymnasium's CartPole-v1 unwrapped and wrapped (one env, a Python
loop), each best of ``--repeats``. The wrapper's overhead is the ratio of wrapped to unwrapped.
Results: ``benchmarks/results/bench_gymnax.json``.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import harness  # noqa: E402

harness.configure_xla(2)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _provenance import machine, provenance  # noqa: E402


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=30)
    p.add_argument("--delay", type=int, default=5)
    p.add_argument("--steps", type=int, default=50_000, help="timed env steps per run (trainer; a multiple of 10k)")
    p.add_argument("--sb3-steps", type=int, default=20_000, help="timed learning steps (SB3)")
    p.add_argument("--env-steps", type=int, default=2000, help="env-only steps per env and repeat")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_gymnax.json"))
    args = p.parse_args()
    if args.quick:
        args.steps, args.sb3_steps, args.env_steps, args.repeats = 10_000, 2000, 500, 2
    return args


def experiment(args, seeds: int):
    """The classic-control study's settings (``experiment=classic_control``: AD-DQN's) for one-step
    DQN on delayed CartPole-v1, past the learning start and then the timed steps."""
    return harness.experiment([
        "experiment=classic_control", "env.id=CartPole-v1", "agent=dqn", f"grid.delays=[{args.delay}]",
        f"grid.seeds=[{','.join(map(str, range(seeds)))}]", f"train.env_steps={10_000 + args.steps}"])


def bench_trainer(args) -> dict:
    from jaxrl_delay.learn.trainer import make_batched

    exp = experiment(args, args.runs)
    init, chunk = make_batched(exp.train_spec)
    states = init(exp.run_params)
    per = 10_000 // exp.slot_steps  # chunks of 10k steps: the first is the learning start, and compiles
    t0 = time.perf_counter()
    states, _ = chunk(states, exp.run_params, 0, per)
    jax.block_until_ready(states)
    compile_and_warm = time.perf_counter() - t0
    walls = []
    for c in range(1, args.steps // 10_000 + 1):
        t0 = time.perf_counter()
        states, metrics = chunk(states, exp.run_params, c * per, per)
        jax.block_until_ready(states)
        walls.append(time.perf_counter() - t0)
        assert np.all(np.isfinite(np.asarray(metrics["loss"])))
    timed = len(walls) * 10_000
    return {"env_steps_per_s": args.runs * timed / sum(walls), "wall_s": sum(walls), "chunk_s": walls,
            "runs": args.runs, "timed_steps_per_run": timed, "warmup_and_compile_s": compile_and_warm}


def delayed_gymnasium(delay: int, noop: int = 0):
    import gymnasium as gym

    class DelayedAction(gym.Wrapper):
        """The action chosen ``delay`` steps earlier acts; ``noop`` until then; cleared at reset."""

        def reset(self, **kwargs):
            self.line = collections.deque([noop] * delay)
            return self.env.reset(**kwargs)

        def step(self, action):
            self.line.append(int(action))
            return self.env.step(self.line.popleft())

    return DelayedAction(gym.make("CartPole-v1"))


def bench_sb3(args) -> dict:
    try:
        import torch
        from stable_baselines3 import DQN
    except ImportError as err:
        return {"skipped": f"stable-baselines3/torch not installed ({err}); pip install -e .[sb3]"}
    torch.set_num_threads(1)
    exp = experiment(args, 1)
    a, segment = exp.train_spec.agent, exp.slot_steps  # the schedules count 500-step segments
    learning_starts = a.learning_starts_episodes * segment
    model = DQN("MlpPolicy", delayed_gymnasium(args.delay), learning_rate=a.learning_rate,
                buffer_size=a.buffer_transitions, learning_starts=learning_starts, batch_size=a.batch_size,
                gamma=a.gamma, train_freq=a.train_every, gradient_steps=1,
                target_update_interval=a.target_period_episodes * segment,
                exploration_fraction=a.epsilon_decay_fraction, exploration_final_eps=a.epsilon_end,
                policy_kwargs={"net_arch": list(a.hidden)}, device="cpu", seed=0, verbose=0)
    model.learn(total_timesteps=learning_starts)
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.sb3_steps, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    return {"env_steps_per_s": args.sb3_steps / wall, "wall_s": wall, "timed_steps": args.sb3_steps,
            "torch_threads": torch.get_num_threads()}


def gymnax_env_only(args) -> dict:
    import gymnax

    import jaxrl_delay as jd

    inner, params = gymnax.make("CartPole-v1")
    wrapped = jd.DelayedAction(inner, d_max=args.delay, noop_action=jnp.int32(0))
    cases = {"gymnax": (inner, params), "gymnax + DelayedAction": (wrapped, wrapped.params(args.delay, params))}
    calls = {}
    for name, (env, p) in cases.items():
        def rollout(key, env=env, p=p):
            keys = jax.random.split(key, args.runs)
            obs, state = jax.vmap(env.reset, in_axes=(0, None))(keys, p)

            def body(carry, k):
                state, total = carry
                ks = jax.random.split(k, args.runs)
                actions = jax.random.randint(k, (args.runs,), 0, 2)
                obs, state, reward, *_ = jax.vmap(env.step, in_axes=(0, 0, 0, None))(ks, state, actions, p)
                return (state, total + reward + obs[:, 0]), None

            return jax.lax.scan(body, (state, jnp.zeros(args.runs)), jax.random.split(key, args.env_steps))[0][1]

        fn = jax.jit(rollout).lower(jax.random.PRNGKey(0)).compile()
        jax.block_until_ready(fn(jax.random.PRNGKey(0)))
        calls[name] = lambda fn=fn: jax.block_until_ready(fn(jax.random.PRNGKey(1)))
    return {name: args.runs * args.env_steps / best for name, best in _best_of_rounds(calls, args.repeats).items()}


def gymnasium_env_only(args) -> dict:
    try:
        import gymnasium as gym
    except ImportError as err:
        return {"skipped": f"gymnasium not installed ({err})"}
    calls = {}
    for name, make in {"gymnasium": lambda: gym.make("CartPole-v1"),
                       "gymnasium + delay wrapper": lambda: delayed_gymnasium(args.delay)}.items():
        env, rng = make(), np.random.default_rng(0)

        def loop(env=env, rng=rng):
            env.reset(seed=0)
            for _ in range(args.env_steps * 10):
                _, _, terminated, truncated, _ = env.step(int(rng.integers(2)))
                if terminated or truncated:
                    env.reset()

        calls[name] = loop
    return {name: args.env_steps * 10 / best for name, best in _best_of_rounds(calls, args.repeats).items()}


def _best_of_rounds(calls: dict, repeats: int) -> dict:
    """The best wall time of each call, the cases interleaved round-robin (the machine drifts)."""
    best = {name: float("inf") for name in calls}
    for _ in range(repeats):
        for name, call in calls.items():
            t0 = time.perf_counter()
            call()
            best[name] = min(best[name], time.perf_counter() - t0)
    return best


def main():
    args = parse_args()
    results = {"provenance": provenance(), "settings": vars(args), "machine": machine()}
    results["env_only"] = {**gymnax_env_only(args), **gymnasium_env_only(args)}
    results["sb3"] = bench_sb3(args)
    results["trainer"] = bench_trainer(args)
    results["machine"]["loadavg_end"] = list(os.getloadavg())
    if "env_steps_per_s" in results["sb3"]:
        results["ratio"] = results["trainer"]["env_steps_per_s"] / results["sb3"]["env_steps_per_s"]
    env = results["env_only"]
    print(f"env only, steps/s: gymnax {env['gymnax']:,.0f}, wrapped {env['gymnax + DelayedAction']:,.0f} "
          f"({env['gymnax + DelayedAction'] / env['gymnax']:.2f}x)", end="")
    if "gymnasium" in env:
        print(f"; gymnasium {env['gymnasium']:,.0f}, wrapped {env['gymnasium + delay wrapper']:,.0f}", end="")
    print(f"\ntrainer ({args.runs} runs): {results['trainer']['env_steps_per_s']:,.0f} env-steps/s")
    if "ratio" in results:
        print(f"SB3 DQN (1 run, torch 1 thread): {results['sb3']['env_steps_per_s']:,.0f} env-steps/s; "
              f"ratio {results['ratio']:.0f}x")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
