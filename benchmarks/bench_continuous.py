"""SAC and TD3 on delayed Pendulum-v1: this trainer (30 vmapped runs) against rejax (30 vmapped runs)
and SB3 (one run), side by side in one process.

    python benchmarks/bench_continuous.py            # ~12 min: widths 64 and 256, 1200 env steps per run
    python benchmarks/bench_continuous.py --quick    # smoke (~1 min): width 64, 4 runs, 600 env steps per run

Every learner trains with the same settings (``agent=sac`` / ``agent=td3``: Adam 1e-3, batch 256,
gamma 0.99, tau 0.005, one update per env step, learning from step 200, a replay of 100k
transitions; TD3's acting noise 0.1, target noise 0.2 clipped at 0.5, actor every 2nd update; SAC's
learned temperature) on Pendulum-v1 with the same action delay (``--delay``, default 2 steps), and
the same MLP widths (``--widths``). Each case is timed over a whole training of ``--steps`` env
steps per run, compiled ahead of time for the JAX cases (``jit(...).lower(...).compile()``, timed
apart); env-steps/s counts every run's steps, the 200 random steps before learning starts included.

* **this trainer**: ``jd.DelayedAction(gymnax Pendulum-v1)`` in the one stack's gymnax experiment
  (``env=gymnax env.id=Pendulum-v1 agent=sac``), ``--runs`` seeds vmapped over the two host devices,
  200-step segments, one compiled call for the whole budget.
* **rejax 0.1.3** (pure JAX, ``jax.jit(jax.vmap(algo.train))`` over ``--runs`` seeds, one env each),
  on the same ``DelayedAction`` env. Its fastest setup: evaluation switched off (``eval_callback``
  replaced by one that does nothing; by default it plays 128 episodes every 4096 steps). Three
  workarounds, needed to run rejax 0.1.3 on a gymnax >= 1.0 env wrapper with these settings:

  - rejax steps gymnax's old five-value API, so its env is wrapped in gymnax's
    ``LegacyStepAPIWrapper``;
  - rejax deep-copies its config, and the wrapper's attribute lookup recurses there, so the wrapper
    gets a ``__deepcopy__`` that returns itself.

  - its TD3 fixes its networks at 64 x 64 with swish (as its DQN fixes 64 x 64), so the actor and the
    critic are replaced after ``create`` with the measured widths and ReLU (SAC takes
    ``hidden_layer_sizes``).
* **SB3** (``stable_baselines3.SAC`` / ``TD3``) on gymnasium's ``Pendulum-v1`` (plain NumPy) inside a
  gymnasium wrapper that applies the action chosen ``delay`` steps earlier (zero first, cleared at
  reset: ``DelayedAction``'s rule), one env, torch on 1 thread, device cpu: the setup an SB3 user
  writes. ``learn(--sb3-steps)`` is timed whole.

Results: ``benchmarks/results/bench_continuous.json``.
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

LEARNING_STARTS = 200  # env steps of random actions before the first update (one segment of 200)


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=30)
    p.add_argument("--delay", type=int, default=2)
    p.add_argument("--steps", type=int, default=1200, help="env steps per run (a multiple of 200, above 200)")
    p.add_argument("--sb3-steps", type=int, default=1200)
    p.add_argument("--widths", default="64,256", help="hidden widths to measure (two layers each)")
    p.add_argument("--learners", default="sac,td3")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_continuous.json"))
    args = p.parse_args()
    if args.quick:
        args.steps, args.sb3_steps, args.widths, args.runs = 600, 600, "64", 4
    return args


def experiment(args, learner: str, width: int, seeds: int):
    return harness.experiment([
        "env=gymnax", "env.id=Pendulum-v1", f"agent={learner}", f"agent.hidden=[{width},{width}]",
        f"grid.delays=[{args.delay}]", f"grid.seeds=[{','.join(map(str, range(seeds)))}]",
        f"train.env_steps={args.steps}", "env.segment_steps=200",
        f"agent.learning_starts_slots={LEARNING_STARTS // 200}"])


def bench_trainer(args, learner: str, width: int) -> dict:
    from jaxrl_delay.learn.trainer import make_batched

    exp = experiment(args, learner, width, args.runs)
    init, chunk = make_batched(exp.train_spec)
    states = init(exp.run_params)
    trips = jnp.int32(exp.n_slots)
    t0 = time.perf_counter()
    compiled = chunk.jitted.lower(states, exp.run_params, 0, exp.n_slots, trips).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(states)
    t0 = time.perf_counter()
    states, metrics = compiled(states, exp.run_params, 0, trips)
    jax.block_until_ready(states)
    wall = time.perf_counter() - t0
    assert np.all(np.isfinite(np.asarray(metrics["loss"])[:, LEARNING_STARTS // 200:])), "NaN in training"
    return {"env_steps_per_s": args.runs * args.steps / wall, "wall_s": wall, "runs": args.runs,
            "steps_per_run": args.steps, "compile_s": compile_s,
            "setup": "one compiled call, runs vmapped over 2 host devices"}


def rejax_env(args):
    import gymnax
    from gymnax.wrappers import LegacyStepAPIWrapper

    import jaxrl_delay as jd

    inner, params = gymnax.make("Pendulum-v1")
    delayed = jd.DelayedAction(inner, d_max=args.delay, noop_action=jnp.zeros((1,)))

    class Legacy(LegacyStepAPIWrapper):
        def __deepcopy__(self, memo):  # rejax deep-copies its config; the wrapper's __getattr__ recurses there
            return self

    return Legacy(delayed), delayed.params(args.delay, params)


def bench_rejax(args, learner: str, width: int) -> dict:
    try:
        import rejax
    except ImportError as err:
        return {"skipped": f"rejax not installed ({err}); pip install rejax==0.1.3"}
    env, env_params = rejax_env(args)
    common = dict(env=env, env_params=env_params, total_timesteps=args.steps, eval_freq=args.steps,
                  skip_initial_evaluation=True, num_envs=1, num_epochs=1, buffer_size=100_000,
                  fill_buffer=LEARNING_STARTS, batch_size=256, learning_rate=1e-3, gamma=0.99, polyak=0.995)
    if learner == "sac":
        algo = rejax.SAC.create(**common, hidden_layer_sizes=(width, width))
    else:
        from flax import linen as nn
        from rejax.networks import DeterministicPolicy, QNetwork

        algo = rejax.TD3.create(**common, exploration_noise=0.1, target_noise=0.2, target_noise_clip=0.5,
                                policy_delay=2)
        # rejax's TD3 fixes its networks at 64 x 64 with swish: the same widths and ReLU as the others.
        space = env.action_space(env_params)
        algo = algo.replace(actor=DeterministicPolicy(int(np.prod(space.shape)), (space.low, space.high),
                                                      hidden_layer_sizes=(width, width), activation=nn.relu),
                            critic=QNetwork(hidden_layer_sizes=(width, width), activation=nn.relu))
    algo = algo.replace(eval_callback=lambda algo, ts, rng: jnp.zeros(()))  # no evaluation while timing
    keys = jax.random.split(jax.random.PRNGKey(0), args.runs)
    t0 = time.perf_counter()
    train = jax.jit(jax.vmap(algo.train)).lower(keys).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(train(keys))
    wall = time.perf_counter() - t0
    return {"env_steps_per_s": args.runs * args.steps / wall, "wall_s": wall, "runs": args.runs,
            "steps_per_run": args.steps, "compile_s": compile_s,
            "setup": "jit(vmap(algo.train)) over seeds, evaluation off"}


def delayed_gymnasium(delay: int):
    import gymnasium as gym

    class DelayedAction(gym.Wrapper):
        """The action chosen ``delay`` steps earlier acts; zero until then; cleared at reset."""

        def reset(self, **kwargs):
            self.line = collections.deque([np.zeros(1, np.float32)] * delay)
            return self.env.reset(**kwargs)

        def step(self, action):
            self.line.append(np.asarray(action, np.float32))
            return self.env.step(self.line.popleft())

    return DelayedAction(gym.make("Pendulum-v1"))


def bench_sb3(args, learner: str, width: int) -> dict:
    try:
        import torch
        from stable_baselines3 import SAC, TD3
        from stable_baselines3.common.noise import NormalActionNoise
    except ImportError as err:
        return {"skipped": f"stable-baselines3/torch not installed ({err}); pip install -e .[sb3]"}
    torch.set_num_threads(1)
    common = dict(learning_rate=1e-3, buffer_size=100_000, learning_starts=LEARNING_STARTS, batch_size=256,
                  gamma=0.99, tau=0.005, train_freq=1, gradient_steps=1,
                  policy_kwargs={"net_arch": [width, width]}, device="cpu", seed=0, verbose=0)
    env = delayed_gymnasium(args.delay)
    if learner == "sac":
        model = SAC("MlpPolicy", env, **common)
    else:
        # Pendulum's box is [-2, 2]: SB3 scales noise in the env's units, so 0.1 of the [-1, 1] scale is 0.2.
        model = TD3("MlpPolicy", env, action_noise=NormalActionNoise(np.zeros(1), 0.2 * np.ones(1)),
                    policy_delay=2, target_policy_noise=0.2, target_noise_clip=0.5, **common)
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.sb3_steps)
    wall = time.perf_counter() - t0
    return {"env_steps_per_s": args.sb3_steps / wall, "wall_s": wall, "steps": args.sb3_steps,
            "torch_threads": torch.get_num_threads(), "setup": "one env, torch 1 thread, cpu"}


def main():
    args = parse_args()
    results = {"args": vars(args), "machine": machine(), "cases": {}}
    for width in [int(w) for w in args.widths.split(",")]:
        for learner in args.learners.split(","):
            case = {"trainer": bench_trainer(args, learner, width),
                    "rejax": bench_rejax(args, learner, width),
                    "sb3": bench_sb3(args, learner, width)}
            ours = case["trainer"]["env_steps_per_s"]
            case["ratios"] = {peer: ours / case[peer]["env_steps_per_s"] for peer in ("rejax", "sb3")
                              if "env_steps_per_s" in case[peer]}
            results["cases"][f"{learner} {width}x{width}"] = case
            print(f"{learner} {width}x{width}: trainer {ours:,.0f} env-steps/s ({args.runs} runs); "
                  + "; ".join(f"{peer} {case[peer].get('env_steps_per_s', float('nan')):,.0f} "
                              f"(x{case['ratios'].get(peer, float('nan')):.1f})" for peer in ("rejax", "sb3")),
                  flush=True)
    results["provenance"] = provenance()
    results["machine"]["loadavg_end"] = list(os.getloadavg())
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(results, indent=2, default=str))
    tmp.replace(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
