"""A benchmark-building study's report: every learner job beside LQG, the full-state LQR and (with
``eval.bounds``) the LQR in hindsight, on the benchmark's own numbers.

``sweeps/benchmark_20story.yaml`` runs one job per learner (``multirun/benchmark_20story/<agent>/``);
an abstaining job gives two learners, its greedy policy and its abstaining one (which, for a residual,
falls back to its base law where it abstains). ``python -m jaxrl_delay.analysis.building_study
[FOLDER ...]`` (default: ``multirun/benchmark_20story`` and the archived
``docs/results/benchmark_20story``) runs nothing: it writes ``FOLDER/building_study.md`` and ``.csv``
from the jobs' results only.

The headline numbers are the benchmark's: for each criterion, the maximum over the held-out records
x intensities (the column a controller is judged on). A learner's is that maximum per seed, then the
mean over seeds with its 95 % bootstrap interval, and the worst seed. The goals (held out):

* at 0 ms, the best learner's J1 (greedy or abstaining) at or below LQG's;
* at 20 ms, an abstaining learner never above 1.0 on J1 or J2: on every seed and every column.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import stats
from ..files import write_text_atomic
from . import cli
from . import frame as F
from .labels import REFERENCES, short
from .tables import csv_text, interval, table_lines

STUDY = "building_study"
CRITERIA = ("J1", "J2", "J3", "J4", "J5", "J6", "J11", "J12", "J13", "J14")
HEADLINE = ("J1", "J2")  # the goals' criteria: peak drift ratio, peak absolute acceleration
BASELINES = ("lqg", "lqr_full_state", "lqr_hindsight")
GOAL_DELAYS = {"matches_lqg": 0.0, "no_harm": 0.02}  # s


def load(folder: Path) -> tuple:
    """(the long table, ``{job: results.json}``) of every finished building job in ``folder`` (a
    sub-folder whose results hold the held-out criteria)."""
    runs = {job: r for job, r in F.summaries({p.parent.name: p.parent for p in sorted(Path(folder).glob(
        "*/results.json"))}).items() if "criteria" in r}
    return F.load({job: Path(folder) / job for job in runs}), runs


def maxima(rows, delay: float, policy: str = "final") -> dict[str, np.ndarray]:
    """Criterion -> each seed's maximum over the held-out columns (seeds in run order) at ``delay``."""
    held = F.select(rows[rows.learner != ""], delay=delay, policy=policy, protocol="held_out")
    return {k: np.array([max(sel.value) for _, sel in held[held.metric == k].groupby("seed", sort=False)],
                        dtype=np.float64) for k in CRITERIA}


def acting_text(rows, delay: float, base: str | None) -> str:
    """How often the abstaining policy acts at ``delay``, in words: a residual corrects its base law,
    anything else commands a force."""
    acting = F.select(rows, delay=delay, policy="abstaining", metric="acting_fraction", protocol="held_out")
    fractions = [np.mean(sel.value.to_numpy()) for _, sel in acting.groupby("seed", sort=False)]
    percent = 100 * np.mean(fractions) if fractions else np.nan
    base = (base or "").upper()
    if percent == 0:
        return (f"it never corrects the {base} (every run chose never to correct on validation, so it is the {base})"
                if base else "it never commands a force (every run chose never to act on validation)")
    return f"it corrects the {base} at {percent:.1f} % of the steps" if base else \
        f"it commands a force at {percent:.1f} % of the steps"


def rows(table, runs: dict) -> list[dict]:
    """One row per (learner or baseline, delay, criterion): mean, interval, worst seed (learners)."""
    out, seen = [], set()
    for job, results in runs.items():
        mine = F.select(table, job=job)
        for delay in F.delays(mine[mine.learner != ""]):
            for name in BASELINES:
                base = F.select(mine, method=name, delay=delay)
                if (name, delay) not in seen and len(base):
                    seen.add((name, delay))
                    out += [dict(label=short(REFERENCES[name]), job=name, delay=delay, criterion=k, mean=v, low=v,
                                 high=v, worst=v, n=1)
                            for k in CRITERIA if len(sel := base[base.metric == k]) for v in [float(max(sel.value))]]
            for policy in ("final", "abstaining"):
                for k, per_seed in maxima(mine, delay, policy).items() if (mine.policy == policy).any() else ():
                    iv = stats.bootstrap_ci(per_seed, seed=0)
                    out.append(dict(label=label_of(job, results, policy), job=job, block=policy, delay=delay,
                                    criterion=k, mean=iv.mean, low=iv.low, high=iv.high, worst=float(per_seed.max()),
                                    n=len(per_seed)))
    return out


def label_of(job: str, results: dict, policy: str) -> str:
    name = results.get("agent", job)
    return f"{name} (abstaining, validated margin)" if policy == "abstaining" else name


def _cell(row: dict | None) -> str:
    if row is None:
        return ""
    worst = "" if row["n"] == 1 else f", worst {row['worst']:.3f}"
    return interval(row["mean"], row["low"], row["high"]).format(3) + worst


def criteria_table(all_rows: list[dict], delay: float) -> list[str]:
    """Criterion (rows) by learner or baseline (columns) at ``delay``."""
    here = [r for r in all_rows if r["delay"] == delay]
    labels = list(dict.fromkeys(r["label"] for r in here))
    return table_lines(["criterion (max over records)", *labels],
                       [[k, *(_cell(next((r for r in here if r["label"] == lab and r["criterion"] == k), None))
                              for lab in labels)] for k in CRITERIA])


def goal_lines(table, runs: dict, all_rows: list[dict]) -> list[str]:
    lines, d0, d20 = [], GOAL_DELAYS["matches_lqg"], GOAL_DELAYS["no_harm"]
    lqg = next((r for r in all_rows if r["job"] == "lqg" and r["delay"] == d0 and r["criterion"] == "J1"), None)
    learners = [r for r in all_rows if r.get("block") and r["delay"] == d0 and r["criterion"] == "J1"]
    if lqg is None or not learners:
        lines.append(f"- **At {d0 * 1000:g} ms, J1 at or below LQG's:** not run (no learner or LQG row at that delay).")
    else:
        best = min(learners, key=lambda r: r["mean"])  # the first of equals: a greedy block before its abstaining one
        others = "; ".join(f"{r['label']} {r['mean']:.3f}" for r in learners if r is not best)
        how = (f"; {acting_text(F.select(table, job=best['job']), d0, runs[best['job']].get('residual_base'))}"
               if best["block"] == "abstaining" else "")
        lines.append(f"- **At {d0 * 1000:g} ms, the best learner's J1 at or below LQG's:** "
                     f"{'yes' if best['mean'] <= lqg['mean'] else '**no**'}: {best['label']} "
                     f"{interval(best['mean'], best['low'], best['high']).format(3)} (worst seed {best['worst']:.3f}) "
                     f"against LQG's {lqg['mean']:.3f}{how}" + (f" (also: {others})." if others else "."))
    abstaining = [job for job in runs if len(F.select(table, job=job, policy="abstaining", delay=d20))]
    if not abstaining:
        lines.append(f"- **At {d20 * 1000:g} ms, an abstaining learner never above 1.0 on J1 or J2:** not run.")
    for job in abstaining:
        mine = F.select(table, job=job)
        worst = {k: float(v.max()) for k, v in maxima(mine, d20, "abstaining").items() if k in HEADLINE}
        name = label_of(job, runs[job], "abstaining")
        lines.append(f"- **At {d20 * 1000:g} ms, {name} never above 1.0 on J1 or J2** "
                     f"(every seed and record x intensity): {'yes' if max(worst.values()) <= 1.0 else '**no**'}: the "
                     f"largest J1 is {worst['J1']:.4f} and the largest J2 {worst['J2']:.4f}; "
                     f"{acting_text(mine, d20, runs[job].get('residual_base'))}.")
    return lines


def write_report(folder: Path) -> Path:
    folder = Path(folder)
    table, runs = load(folder)
    if not runs:
        raise ValueError(f"{folder}: no finished building job (a sub-folder with a building's results.json)")
    all_rows = rows(table, runs)
    first = next(iter(runs.values()))
    b = first["building"]
    columns = ", ".join(c["label"] for c in first["criteria"]["columns"])
    job_list = ", ".join(f"`{name}` ({results['episodes']} episodes)" for name, results in runs.items())
    lines = [f"# Benchmark building study: {b['name']}", "",
             f"`{b['name']}`: {b['n_floors']} floors, {b['n_devices']} devices, {b['n_sensors']} sensors "
             f"(accelerometers at floors {', '.join(map(str, b['accelerometer_floors'])) or 'none'}"
             f"{', the ground' if b['observe_ground'] else ''}). Jobs: {job_list} of {first['slot_steps']} steps on "
             f"fresh synthetic motions, {first['n_seeds']} seeds each. Held out: {columns}. Each criterion is "
             "controlled / uncontrolled for the same record and intensity; a cell is its maximum over those columns, "
             "the benchmark's headline, per seed: the mean over seeds [95 % bootstrap interval] and the worst seed. "
             "LQG and full-state LQR are designed for each delay, noise-free.", "", "## The goals (held out)", "",
             *goal_lines(table, runs, all_rows), ""]
    for delay in sorted({r["delay"] for r in all_rows}):
        lines += [f"## {delay * 1000:g} ms", "", *criteria_table(all_rows, delay)]
    lines += ["Every number: [`building_study.csv`](building_study.csv). Regenerate: "
              f"`python -m jaxrl_delay.analysis.building_study {folder}`."]
    write_text_atomic(folder / f"{STUDY}.csv", csv_text(
        ["label", "job", "delay_s", "criterion", "mean", "low", "high", "worst_seed", "n"],
        [[r["label"], r["job"], r["delay"], r["criterion"], *(f"{r[k]:.6g}" for k in ("mean", "low", "high", "worst")),
          r["n"]] for r in all_rows]))
    out = folder / f"{STUDY}.md"
    write_text_atomic(out, "\n".join(lines) + "\n")
    return out


Report, main = cli.report(__name__, __doc__, "benchmark_20story", lambda folder, args: write_report(folder))


if __name__ == "__main__":
    main()
