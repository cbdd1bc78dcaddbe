"""A benchmark-building study's report: every learner job beside LQG, the full-state LQR and (with
``eval.bounds``) the LQR in hindsight (the full-state LQR chosen per record in hindsight: an
optimistic per-record selection, not a controller), on the benchmark's own numbers.

``sweeps/benchmark_20story.yaml`` runs one job per learner (``multirun/benchmark_20story/<agent>/``):
TD3 on the sensors (``td3``), TD3 correcting the LQG (``td3_lqg_residual``) and the abstaining TD3
(``td3_abstaining``, scored by its ``calibrated`` block); an abstaining residual such as
``sac_lqg_residual_safe`` gives two learners, its greedy ``final`` block and its ``calibrated`` one,
which falls back to the LQG where it abstains. ``python -m jaxrl_delay.analysis.building_study
FOLDER`` runs nothing: it writes ``FOLDER/building_study.md`` and ``.csv`` from the jobs'
``results.json`` only.

The headline numbers are the benchmark's: for each criterion, the maximum over the held-out records
x intensities (the column a controller is judged on). A learner's is that maximum per seed, then the
mean over seeds with its 95 % bootstrap interval, and the worst seed. The goals (held out):

* at 0 ms, the best learner's J1 (greedy or abstaining) at or below LQG's;
* at 20 ms, an abstaining learner never above 1.0 on J1 or J2: on every seed and every column.
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path

import numpy as np

from .. import stats
from ..files import write_text_atomic
from ..run.results_table import load_results
from .delay_curve import ReportCallback

STUDY = "building_study"
CRITERIA = ("J1", "J2", "J3", "J4", "J5", "J6", "J11", "J12", "J13", "J14")
HEADLINE = ("J1", "J2")  # the goals' criteria: peak drift ratio, peak absolute acceleration
BASELINES = {"lqg": "LQG (the sample controller, on the sensors)", "lqr_full_state": "full-state LQR",
             "lqr_hindsight": "LQR in hindsight (full-state LQR chosen per column; a selection, not a controller)"}
GOAL_DELAYS = {"matches_lqg": 0.0, "no_harm": 0.02}  # s


def load(folder: Path) -> dict[str, dict]:
    """``{job: results}`` of every finished building job in ``folder`` (a sub-folder with results.json)."""
    out = {}
    for path in sorted(Path(folder).glob("*/results.json")):
        results = load_results(path)
        if results.get("kind") == "building":
            out[path.parent.name] = results
    return out


def blocks_of(results: dict) -> list[str]:
    """The learner blocks a job scored: ``final`` and, with abstention, ``calibrated``."""
    return [b for b in ("final", "calibrated") if b in results["criteria"]]


def label_of(job: str, results: dict, block: str) -> str:
    name = results.get("agent", job)
    return f"{name} (abstaining, validated margin)" if block == "calibrated" else name


def acting_text(results: dict, delay: float) -> str:
    """How often the calibrated block acts at ``delay``, in words: a residual corrects its base law,
    anything else commands a force."""
    fractions = [np.mean(a) for a, r in zip(results["criteria"].get("acting_fraction", {}).get("calibrated", []),
                                            results["runs"]) if float(r["delay_s"]) == delay]
    percent = 100 * np.mean(fractions) if fractions else np.nan
    base = (results.get("residual_on") or "").upper()
    if percent == 0:
        return (f"it never corrects the {base} (every run chose never to correct on validation, so it is the {base})"
                if base else "it never commands a force (every run chose never to act on validation)")
    return f"it corrects the {base} at {percent:.1f} % of the steps" if base else \
        f"it commands a force at {percent:.1f} % of the steps"


def delays_of(results: dict) -> list[float]:
    return list(dict.fromkeys(float(r["delay_s"]) for r in results["runs"]))


def seed_maxima(results: dict, block: str, delay: float, key: str) -> np.ndarray:
    """(seeds,) each run's maximum of ``key`` over the held-out columns, at ``delay``."""
    rows = results["criteria"][block]
    return np.array([max(col[key] for col in rows[i]) for i, r in enumerate(results["runs"])
                     if float(r["delay_s"]) == delay], dtype=np.float64)


def baseline_maximum(results: dict, name: str, delay: float, key: str) -> float | None:
    rows = results["criteria"].get("baselines", {}).get(name, {}).get(str(delay))
    return None if not rows else float(max(col[key] for col in rows))


def rows(jobs: dict[str, dict]) -> list[dict]:
    """One row per (learner or baseline, delay, criterion): mean, interval, worst seed (learners)."""
    out, baselines_seen = [], set()
    for job, results in jobs.items():
        for delay in delays_of(results):
            for name, label in BASELINES.items():
                if (name, delay) in baselines_seen:
                    continue
                values = {k: baseline_maximum(results, name, delay, k) for k in CRITERIA}
                if values["J1"] is not None:
                    baselines_seen.add((name, delay))
                    out += [dict(label=label, job=name, delay=delay, criterion=k, mean=v, low=v, high=v, worst=v,
                                 n=1) for k, v in values.items() if v is not None]
            for block in blocks_of(results):
                for k in CRITERIA:
                    per_seed = seed_maxima(results, block, delay, k)
                    iv = stats.bootstrap_ci(per_seed, seed=0)
                    out.append(dict(label=label_of(job, results, block), job=job, block=block, delay=delay,
                                    criterion=k, mean=iv.mean, low=iv.low, high=iv.high, worst=float(per_seed.max()),
                                    n=len(per_seed)))
    return out


def _cell(row: dict | None) -> str:
    if row is None:
        return ""
    if row["n"] == 1:
        return f"{row['mean']:.3f}"
    return f"{row['mean']:.3f} [{row['low']:.3f}, {row['high']:.3f}], worst {row['worst']:.3f}"


def table_lines(all_rows: list[dict], delay: float) -> list[str]:
    here = [r for r in all_rows if r["delay"] == delay]
    labels = list(dict.fromkeys(r["label"] for r in here))
    lines = ["| criterion (max over records) | " + " | ".join(labels) + " |",
             "|---|" + "---|" * len(labels)]
    for k in CRITERIA:
        cells = [_cell(next((r for r in here if r["label"] == lab and r["criterion"] == k), None)) for lab in labels]
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    return lines


def goal_lines(jobs: dict[str, dict], all_rows: list[dict]) -> list[str]:
    lines = []
    d0 = GOAL_DELAYS["matches_lqg"]
    lqg = next((r for r in all_rows if r["job"] == "lqg" and r["delay"] == d0 and r["criterion"] == "J1"), None)
    learners = [r for r in all_rows if r.get("block") and r["delay"] == d0 and r["criterion"] == "J1"]
    if lqg is None or not learners:
        lines.append(f"- **At {d0 * 1000:g} ms, J1 at or below LQG's:** not run (no learner or LQG row at that delay).")
    else:
        best = min(learners, key=lambda r: r["mean"])  # the first of equals: a greedy block before its abstaining one
        verdict = "yes" if best["mean"] <= lqg["mean"] else "**no**"
        others = "; ".join(f"{r['label']} {r['mean']:.3f}" for r in learners if r is not best)
        how = f"; {acting_text(jobs[best['job']], d0)}" if best["block"] == "calibrated" else ""
        lines.append(f"- **At {d0 * 1000:g} ms, the best learner's J1 at or below LQG's:** {verdict}: {best['label']} "
                     f"{best['mean']:.3f} [{best['low']:.3f}, {best['high']:.3f}] (worst seed {best['worst']:.3f}) "
                     f"against LQG's {lqg['mean']:.3f}{how}" + (f" (also: {others})." if others else "."))
    d20 = GOAL_DELAYS["no_harm"]
    abstaining = [(job, r) for job, r in jobs.items() if "calibrated" in r["criteria"] and d20 in delays_of(r)]
    if not abstaining:
        lines.append(f"- **At {d20 * 1000:g} ms, an abstaining learner never above 1.0 on J1 or J2:** not run.")
    for job, results in abstaining:
        worst = {k: float(seed_maxima(results, "calibrated", d20, k).max()) for k in HEADLINE}
        verdict = "yes" if max(worst.values()) <= 1.0 else "**no**"
        lines.append(f"- **At {d20 * 1000:g} ms, {label_of(job, results, 'calibrated')} never above 1.0 on J1 or J2** "
                     f"(every seed and record x intensity): {verdict}: the largest J1 is {worst['J1']:.4f} and the "
                     f"largest J2 {worst['J2']:.4f}; {acting_text(results, d20)}.")
    return lines


def csv_text(all_rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["label", "job", "delay_s", "criterion", "mean", "low", "high", "worst_seed", "n"])
    for r in all_rows:
        w.writerow([r["label"], r["job"], r["delay"], r["criterion"], f"{r['mean']:.6g}", f"{r['low']:.6g}",
                    f"{r['high']:.6g}", f"{r['worst']:.6g}", r["n"]])
    return buf.getvalue()


def write_report(folder: Path) -> Path:
    folder = Path(folder)
    jobs = load(folder)
    if not jobs:
        raise ValueError(f"{folder}: no finished building job (a sub-folder with a building's results.json)")
    all_rows = rows(jobs)
    first = next(iter(jobs.values()))
    b = first["building"]
    columns = ", ".join(c["label"] for c in first["criteria"]["columns"])
    job_list = ", ".join(f"`{name}` ({results['episodes']} episodes)" for name, results in jobs.items())
    lines = [f"# Benchmark building study: {b['name']}", "",
             f"`{b['name']}`: {b['n_floors']} floors, {b['n_devices']} devices, {b['n_sensors']} sensors "
             f"(accelerometers at floors {', '.join(map(str, b['accelerometer_floors'])) or 'none'}"
             f"{', the ground' if b['observe_ground'] else ''}). Jobs: "
             f"{job_list} of {first['slot_steps']} "
             f"steps on fresh synthetic motions, {first['n_seeds']} seeds each. Held out: {columns}. Each criterion is controlled / uncontrolled for the same "
             "record and intensity; a cell is its maximum over those columns, the benchmark's headline, per seed: "
             "the mean over seeds [95 % bootstrap interval] and the worst seed. LQG and full-state LQR are designed "
             "for each delay, noise-free.", "", "## The goals (held out)", "", *goal_lines(jobs, all_rows), ""]
    for delay in sorted({r["delay"] for r in all_rows}):
        lines += [f"## {delay * 1000:g} ms", "", *table_lines(all_rows, delay), ""]
    lines += ["Every number: [`building_study.csv`](building_study.csv). Regenerate: "
              f"`python -m jaxrl_delay.analysis.building_study {folder}`."]
    write_text_atomic(folder / f"{STUDY}.csv", csv_text(all_rows))
    out = folder / f"{STUDY}.md"
    write_text_atomic(out, "\n".join(lines) + "\n")
    return out


class Report(ReportCallback):
    """The Hydra callback of ``sweeps/benchmark_20story.yaml``: the report when the multirun ends."""

    def render(self, folder: Path) -> Path:
        return write_report(folder)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("folders", nargs="+", type=Path)
    for folder in parser.parse_args(argv).folders:
        print(f"report: {write_report(folder)}")


if __name__ == "__main__":
    main()
