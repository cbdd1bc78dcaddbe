"""The 30-run JAX trainer of two checkouts, side by side: candidate / baseline env-steps/s.

Each checkout is timed by its OWN ``benchmarks/bench_train.py`` (the ``jax_30`` case: 30 runs,
6000-step episodes, the full settings; JAX only), in a fresh subprocess with
``PYTHONPATH=<checkout>``, so each imports its own ``jaxrl_delay`` (checked before timing). The
subprocesses alternate, baseline and candidate, for ``--rounds`` rounds; the order flips every
round (B C, C B, B C, ...) so a steady drift of the machine's speed does not favour either. Each
subprocess times ``--episodes`` learning episodes after compiling and warming up.

Printed: best and median env-steps/s over all timed episodes of each checkout, the
candidate/baseline ratio of the bests and of the medians, and the median of the per-round
ratios (each round's two subprocesses ran back to back; the most drift-proof figure).

Usage:
    python benchmarks/compare_trainers.py --baseline /work/old --candidate /work/main --rounds 3
    # --episodes N (timed episodes per subprocess, default 3), --devices N (default 2),
    # --out PATH (default benchmarks/results/compare_trainers.json), --extra-baseline "...",
    # --extra-candidate "..." (more flags for that checkout's bench_train.py)

A baseline whose bench_train.py has a ``--no-reference`` flag (it also times a reference trainer)
gets it, found by reading its flags; nothing is changed there.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from _provenance import git_commit, git_dirty, provenance  # noqa: E402
CASE = "jax_30"


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", required=True, help="checkout (repository root) of the baseline")
    ap.add_argument("--candidate", required=True, help="checkout (repository root) of the candidate")
    ap.add_argument("--rounds", type=int, default=3, help="subprocess rounds, one subprocess per checkout each")
    ap.add_argument("--episodes", type=int, default=3, help="timed episodes per subprocess (its --rounds)")
    ap.add_argument("--devices", type=int, default=2, help="host devices, passed on (default 2)")
    ap.add_argument("--extra-baseline", default="", help="extra flags for the baseline's bench_train.py")
    ap.add_argument("--extra-candidate", default="", help="extra flags for the candidate's bench_train.py")
    ap.add_argument("--out", default=None, help="JSON path (default benchmarks/results/compare_trainers.json)")
    args = ap.parse_args(argv)
    if args.rounds < 1 or args.episodes < 1:
        ap.error("--rounds and --episodes must be at least 1")
    return args


def script_of(checkout: Path) -> Path:
    script = checkout / "benchmarks" / "bench_train.py"
    if not script.is_file():
        raise SystemExit(f"{script} not found")
    return script


def env_for(checkout: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(checkout)
    env.setdefault("JAX_PLATFORMS", "cpu")
    return env


def check_imports_own_package(checkout: Path) -> str:
    """The jaxrl_delay that ``PYTHONPATH=<checkout>`` imports must be the checkout's own."""
    code = "import jaxrl_delay, pathlib; print(pathlib.Path(jaxrl_delay.__file__).resolve().parent)"
    out = subprocess.run([sys.executable, "-c", code], env=env_for(checkout), cwd=checkout,
                         capture_output=True, text=True, check=True).stdout.strip()
    if Path(out) != (checkout / "jaxrl_delay").resolve():
        raise SystemExit(f"PYTHONPATH={checkout} imports jaxrl_delay from {out}, not from the checkout")
    return out


def flags_for(script: Path, episodes: int, devices: int, extra: str) -> list[str]:
    flags = ["--skip-sb3", "--runs", "30", "--rounds", str(episodes), "--devices", str(devices)]
    if "--no-reference" in script.read_text():  # the old layout: do not time its reference trainer
        flags.append("--no-reference")
    return flags + shlex.split(extra)


def run_one(label: str, checkout: Path, flags: list[str], tmp: Path, index: int) -> dict:
    out = tmp / f"{label}_{index}.json"
    cmd = [sys.executable, str(script_of(checkout)), *flags, "--out", str(out)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env_for(checkout), cwd=checkout, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.stderr.write(proc.stdout[-4000:] + proc.stderr[-4000:])
        raise SystemExit(f"{label} ({checkout}) failed with exit code {proc.returncode}: {shlex.join(cmd)}")
    res = json.loads(out.read_text())
    case = res["jax"][CASE]
    walls = case["episode_wall_s"]
    steps = res["settings"]["episode_steps"]
    rates = [case["runs"] * steps / w for w in walls]
    return {
        "label": label, "checkout": str(checkout), "command": shlex.join(cmd), "process_s": wall,
        "env_steps_per_s": rates, "best": max(rates), "median": statistics.median(rates),
        "cpu_utilisation": case["cpu_utilisation"], "compile_s": case["compile_s"],
        "episode_steps": steps, "loadavg": [res["machine"]["loadavg_start"], res["machine"].get("loadavg_end")],
    }


def main(args) -> dict:
    t_start = time.perf_counter()
    checkouts = {"baseline": Path(args.baseline).resolve(), "candidate": Path(args.candidate).resolve()}
    extra = {"baseline": args.extra_baseline, "candidate": args.extra_candidate}
    packages, flags = {}, {}
    for label, co in checkouts.items():
        packages[label] = check_imports_own_package(co)
        flags[label] = flags_for(script_of(co), args.episodes, args.devices, extra[label])
        print(f"{label:>9s}: {co} (package {packages[label]}), flags {shlex.join(flags[label])}", flush=True)

    samples = {label: [] for label in checkouts}
    per_round = []
    with tempfile.TemporaryDirectory(prefix="compare_trainers_") as tmp:
        for r in range(args.rounds):
            order = ("baseline", "candidate") if r % 2 == 0 else ("candidate", "baseline")
            this = {}
            for label in order:
                s = run_one(label, checkouts[label], flags[label], Path(tmp), r)
                samples[label].append(s)
                this[label] = s
                print(f"  round {r + 1}/{args.rounds} {label:>9s}: best {s['best'] / 1e3:6.1f}k, median "
                      f"{s['median'] / 1e3:6.1f}k env-steps/s, cpu util {s['cpu_utilisation']:.2f}, "
                      f"compile {s['compile_s']:.1f} s, process {s['process_s']:.0f} s", flush=True)
            per_round.append(this["candidate"]["best"] / this["baseline"]["best"])

    summary = {}
    for label, ss in samples.items():
        rates = [x for s in ss for x in s["env_steps_per_s"]]
        summary[label] = {"checkout": str(checkouts[label]), "package": packages[label],
                          "git_commit": git_commit(checkouts[label]), "git_dirty": git_dirty(checkouts[label]),
                          "env_steps_per_s_best": max(rates), "env_steps_per_s_median": statistics.median(rates),
                          "episodes": len(rates)}
    b, c = summary["baseline"], summary["candidate"]
    ratios = {
        "best": c["env_steps_per_s_best"] / b["env_steps_per_s_best"],
        "median": c["env_steps_per_s_median"] / b["env_steps_per_s_median"],
        "per_round_best": per_round,
        "median_of_per_round_best": statistics.median(per_round),
    }
    print(f"\n{CASE} (30 runs, {samples['baseline'][0]['episode_steps']}-step episodes), "
          f"{args.rounds} rounds x {args.episodes} episodes per checkout:")
    print(f"{'':>10s} {'best':>9s} {'median':>9s}  checkout")
    for label in checkouts:
        s = summary[label]
        print(f"{label:>10s} {s['env_steps_per_s_best'] / 1e3:8.1f}k {s['env_steps_per_s_median'] / 1e3:8.1f}k  "
              f"{s['checkout']}")
    print(f"candidate / baseline: best {ratios['best']:.3f}x, median {ratios['median']:.3f}x, "
          f"per round {', '.join(f'{x:.3f}' for x in per_round)} (median {ratios['median_of_per_round_best']:.3f}x)")

    result = {"provenance": provenance(), "settings": vars(args) | {"case": CASE, "flags": flags},
              "summary": summary, "ratio": ratios, "samples": samples, "total_s": time.perf_counter() - t_start}
    out = Path(args.out) if args.out else HERE / "results" / "compare_trainers.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2, default=str) + "\n")
    print(f"wrote {out} ({result['total_s']:.0f} s)")
    return result


if __name__ == "__main__":
    main(parse_args())
