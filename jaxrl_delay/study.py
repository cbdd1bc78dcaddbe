"""A study: several experiments (programs of different shapes) and one report over all of them.

``python -m jaxrl_delay.study [--episodes N] [--seeds N] [--out DIR] [--only PART ...]`` runs each
part as its own ``python -m jaxrl_delay`` job in ``DIR/<part>/`` (so every part checkpoints,
resumes and is never recomputed once finished), then writes ``DIR/study.md``: every part's table,
the paired comparisons, the held-out scores and the ablations, with the measured wall times.

Parts that share shapes could share one program; they are separate here because their tables are
separate (ablations) or their shapes differ (the delay-aware learner observes 1000 more inputs).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from . import report

ROOT = Path(__file__).resolve().parents[1]


def _records_dir() -> Path:
    return Path(os.environ.get("JAXRL_DELAY_RECORDS", ROOT.parent / "shared" / "data" / "records"))


def parts(seeds: int, episodes: int) -> dict[str, dict]:
    """Each part: overrides for ``python -m jaxrl_delay`` and a description."""
    rec = _records_dir()
    held_out = [str(rec / n) for n in ("RSN879_LANDERS_LCN345.AT2", "RSN6_IMPVALL.I_I-ELC180.AT2", "elCentro.AT2")]
    seed_list = "[" + ",".join(str(s) for s in range(seeds)) + "]"
    common = [f"grid.seeds={seed_list}", f"train.episodes={episodes}"]
    held = "eval.records=[" + ",".join(held_out) + "]"
    two_delays = "grid.delays=[0.0,5.0]"
    # Ablations that change both learners run both; those that only touch the filtered target run the
    # filtered learner alone: its one-step partner would repeat the `methods` part's run (random streams
    # depend on the seed alone, train.run_key), so the report pairs it with that run instead.
    both = ["experiment=paper_matched", *common, two_delays, "grid.methods=[one_step,filtered]", "eval.lqr=false"]
    filtered_only = ["experiment=paper_matched", *common, two_delays, "grid.methods=[filtered]", "eval.lqr=false"]
    return {
        "methods": {
            "about": "paper_matched, Lucerne 260 (in-sample, the paper's protocol) and three held-out records: "
                  "every learner that shares one program",
            "overrides": ["experiment=paper_matched", *common, "grid.methods=[one_step,n_step,delay_shifted,filtered]",
                       held]},
        "paper_structure": {
            "about": "the structure exactly as the paper states it (T = 0.1 s, damping ratio 0.994), delay 0",
            "overrides": ["experiment=paper", *common, "grid.delays=[0.0]", "grid.methods=[one_step,filtered]"]},
        "synthetic_training": {
            "about": "held-out protocol: trained on a fresh synthetic motion every episode, scored on real records",
            "overrides": ["experiment=generalisation", *common, two_delays, "grid.methods=[one_step,filtered]"]},
        "delay_aware": {
            "about": "one-step DQN that observes the forces in flight (a separate program: 1000 more inputs); "
                  "at delay 0 nothing is in flight, so it runs at 5 and 10 s only",
            "overrides": ["experiment=paper_matched", *common, "agent=delay_aware", "grid.methods=[one_step]", "grid.delays=[5.0,10.0]", held,
                       "eval.lqr=false"],
            "against": {"part": "methods", "method": "one_step"}},
        "ablation_sync50": {"about": "target network synced every 50 episodes (the paper) instead of every episode",
                                "overrides": [*both, "agent.target_period_episodes=50"], "against": {"part": "methods"}},
        "ablation_penalty_per_N": {"about": "the paper's literal force penalty, 0.005 per N",
                                       "overrides": [*both, "env.force_unit=N"], "against": {"part": "methods"}},
        "ablation_no_penalty": {"about": "no force penalty", "overrides": [*both, "env.force_penalty=0.0"],
                                    "against": {"part": "methods"}},
        "ablation_unscaled": {"about": "target weights not divided by their sum (the paper's literal target)",
                                  "overrides": [*filtered_only, "target.scaling=none"], "against": {"part": "methods"}},
        "ablation_p05": {"about": "filter threshold p = 5 %", "overrides": [*filtered_only, "target.filter_threshold=0.05"],
                             "against": {"part": "methods"}},
        "ablation_p30": {"about": "filter threshold p = 30 %", "overrides": [*filtered_only, "target.filter_threshold=0.30"],
                             "against": {"part": "methods"}},
        "ablation_geometric_bootstrap": {"about": "gamma_(n+1) = 0.99^(n+1) instead of the filter value after the cut",
                                             "overrides": [*filtered_only, "target.filter_bootstrap=geometric"],
                                             "against": {"part": "methods"}},
    }


def run_part(name: str, overrides: list[str], out: Path) -> float:
    cmd = [sys.executable, "-m", "jaxrl_delay", *overrides, f"name={name}", f"hydra.run.dir={out / name}"]
    print("$", " ".join(cmd), flush=True)
    t0 = time.time()
    subprocess.run(cmd, cwd=ROOT, check=True)
    return time.time() - t0


def _headline(results: dict, metric: str = "displacement") -> list[str]:
    """Final-policy peak-displacement improvement per method and delay, with best-of and chance."""
    lines = []
    rows = [r for r in report.results_rows(results) if r["quantity"] == "Peak Dis."]
    for r in rows:
        extra = ""
        if "best" in r:
            extra = (f"; best of training {r['best']:.1f} [{r['best_low']:.1f}, {r['best_high']:.1f}]"
                     f", chance level {r['chance']:.1f} [{r['chance_low']:.1f}, {r['chance_high']:.1f}]"
                     if "chance" in r else f"; best of training {r['best']:.1f}")
        lines.append(f"| {r['record']} | {r['protocol']} | {r['delay_s']:g} | {r['method']} | "
                     f"{r['improvement']:.1f} [{r['improvement_low']:.1f}, {r['improvement_high']:.1f}]{extra} |")
    return lines


def write_study(out: Path, spec: dict, walls: dict) -> Path:
    md = ["# jaxrl_delay study", ""]
    total = 0.0
    for name, part in spec.items():
        path = out / name / "results.json"
        if not path.exists():
            md += [f"## {name}", "", f"_{part['about']}_", "", "not run (no results.json)", ""]
            continue
        results = json.loads(path.read_text())
        wall = results["timings"]["total_s"]
        total += wall
        md += [f"## {name}", "", f"_{part['about']}_", "",
               (f"Overrides: `{' '.join(part['overrides'])}`. Wall time {wall / 60:.1f} min "
               f"({results['n_seeds']} seeds, {results['episodes']} episodes)."), "",
               "Peak displacement improvement, % (final policy; mean and 95 % bootstrap interval over seeds):", "",
               "| record | protocol | delay [s] | method | final (best of training, chance level) |",
               "|---|---|---|---|---|", *_headline(results), ""]
        paired = report.paired_rows(results)
        if paired:
            md += ["Paired by seed against one-step DQN (final policy, peak displacement improvement):", ""]
            md += [f"- {p['record']}, delay {p['delay_s']:g} s: {p['summary']}" for p in paired]
            md.append("")
        md += [f"Full table: [`{name}/results.md`]({name}/results.md)", ""]
    md.insert(2, f"Measured wall time of all parts: {total / 60:.1f} min on this machine.\n")
    path = out / "study.md"
    path.write_text("\n".join(md))
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "outputs" / "paper_study"))
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--only", nargs="*", help="run only these parts (the report covers all that exist)")
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args(argv)
    if args.seeds < 1 or args.episodes < 1:
        ap.error("--seeds and --episodes must be at least 1")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    spec = parts(args.seeds, args.episodes)
    unknown = set(args.only or []) - set(spec)
    if unknown:
        ap.error(f"--only: unknown parts {sorted(unknown)}; choose from {sorted(spec)}")
    walls = {}
    if not args.report_only:
        for name, part in spec.items():
            if args.only and name not in args.only:
                continue
            walls[name] = run_part(name, part["overrides"], out)
    print(f"report: {write_study(out, spec, walls)}")


if __name__ == "__main__":
    main()
