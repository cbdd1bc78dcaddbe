"""The delay-aware learner (it observes the 1000 commands in flight at 10 s) beside the plain one.

What is timed, side by side in one process and round-robin (this machine's speed drifts): whole
training episodes of ``trainer.make_batched`` at 30 runs (seeds 0..29), delay 10 s (1000 steps),
one-step targets, the DQN defaults (batch 50 every 4 steps, replay 10 episodes), preset
``paper_matched`` with ``default_motion()``, 6000-step episodes, built by the runner
(``agent=dqn``, with ``observe=pending`` for the delay-aware one), in three cases:

* ``plain``: the paper's 6 inputs (the learner ``bench_train.py`` times);
* ``pending, commands stored``: 1006 inputs, the replay stores the 6 others and the actions
  (``TrainSpec(store_commands=True)``, the default);
* ``pending, observations stored``: 1006 inputs, the replay stores whole observations
  (``store_commands=False``).

Each case's program is compiled AOT first (timed apart), one collecting and one learning episode
warm it up, then ``--rounds`` learning episodes are timed per case. It reports env-steps/s (best,
median), the replay's bytes per run, and the arithmetic a learning step needs: the 1006-wide first
layer makes each sampled transition cost about 3 x 2 x 1006 x 40 FLOP (forward, weight gradient
and the target net), 12.5 transitions per env step.

Usage: ``python benchmarks/bench_delay_aware.py [--runs 30] [--rounds 3] [--quick] [--out PATH]``
(``--quick``: 1000-step episodes, d_max 200, 6 runs, 1 round, for CI-sized smoke runs).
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


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--devices", type=int, default=2)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=str(_HERE / "results" / "bench_delay_aware.json"))
    args = ap.parse_args(argv)
    if args.runs < 1 or args.rounds < 1 or args.devices < 1:
        ap.error("--runs, --rounds and --devices must be at least 1")
    if args.quick:
        args.runs, args.rounds = min(args.runs, 6), 1
    return args


if __name__ == "__main__":
    ARGS = parse_args()
    harness.configure_xla(ARGS.devices)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from jaxrl_delay.learn import trainer as train  # noqa: E402


class Case:
    """One compiled training program and its state, timed one episode per call."""

    def __init__(self, name: str, observe_pending: bool, store_commands: bool, args):
        self.name = name
        steps, d_max = (1000, 200) if args.quick else (6000, 1000)
        exp = harness.experiment([
            "structure=paper_matched", "ground_motion=default", "agent=dqn", "methods=one_step",
            *(["observe=pending"] if observe_pending else []),
            f"env.episode_steps={steps}", f"env.d_max_steps={d_max}", f"grid.delays=[{d_max * 0.01:g}]",
            f"grid.seeds=[{','.join(map(str, range(args.runs)))}]", f"agent.buffer_transitions={10 * steps}",
            "eval.records=[]"])
        env = exp.train_spec.env
        spec = dataclasses.replace(exp.train_spec, store_commands=store_commands)
        self.n, self.steps = args.runs, steps
        self.runs, _ = train.pad_runs(exp.run_params, len(jax.local_devices()))
        init, chunk = train.make_batched(spec)
        self.init = init
        self.states = init(self.runs)
        self.replay_bytes_per_run = sum(x.nbytes for x in jax.tree.leaves(self.states.replay)) / self.runs.seed.shape[0]
        self.inputs = env.observation_size
        self.trips = jnp.int32(1)
        t0 = time.perf_counter()
        self.compiled = chunk.jitted.lower(self.states, self.runs, 0, 1, self.trips).compile()
        self.compile_s = time.perf_counter() - t0
        self.episode, self.walls = 0, []
        self.step()  # collects (learning starts after one episode)
        self.step()  # the first learning episode: warm-up

    def step(self) -> float:
        t0 = time.perf_counter()
        self.states, metrics = self.compiled(self.states, self.runs, self.episode, self.trips)
        jax.block_until_ready((self.states, metrics))
        self.episode += 1
        return time.perf_counter() - t0

    def summary(self) -> dict:
        rates = [self.n * self.steps / w for w in self.walls]
        flop = 3 * 2 * self.inputs * 40 * (50 / 4)  # the first layer's share per env step (see the docstring)
        return {"runs": self.n, "inputs": self.inputs, "env_steps_per_s_best": max(rates),
                "env_steps_per_s_median": statistics.median(rates), "episode_wall_s": self.walls,
                "compile_s": self.compile_s, "replay_mb_per_run": self.replay_bytes_per_run / 1e6,
                "first_layer_gflop_per_s_at_best": flop * max(rates) / 1e9}


def main(args) -> dict:
    specs = [("plain", False, True), ("pending, commands stored", True, True),
             ("pending, observations stored", True, False)]
    cases = []
    for name, pending, store in specs:
        cases.append(Case(name, pending, store, args))
        print(f"  {name}: compile {cases[-1].compile_s:.1f} s, replay {cases[-1].replay_bytes_per_run / 1e6:.1f} MB "
              f"per run", flush=True)
    for _ in range(args.rounds):
        for c in cases:
            c.walls.append(c.step())
    out = {"provenance": provenance(), "machine": {**machine(), "loadavg_end": list(os.getloadavg())},
           "settings": {"runs": args.runs, "rounds": args.rounds, "quick": args.quick},
           "cases": {c.name: c.summary() for c in cases}}
    print(f"\n{'case':>30s} {'inputs':>7s} {'env-steps/s best':>17s} {'median':>10s} {'replay MB/run':>14s}")
    for name, s in out["cases"].items():
        print(f"{name:>30s} {s['inputs']:7d} {s['env_steps_per_s_best']:17,.0f} {s['env_steps_per_s_median']:10,.0f} "
              f"{s['replay_mb_per_run']:14.1f}")
    new, old = out["cases"]["pending, commands stored"], out["cases"]["pending, observations stored"]
    print(f"commands stored / observations stored: {new['env_steps_per_s_best'] / old['env_steps_per_s_best']:.2f}x "
          f"(best); replay {old['replay_mb_per_run'] / new['replay_mb_per_run']:.0f}x smaller")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main(ARGS)
    sys.exit(0)
