"""A benchmark-building study's report: every learner job beside the benchmark's sample LQG (where
the plant has its layout), the project's LQG, the full-state LQR and (with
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

* at 0 ms, the best learner's J1 and J2 (greedy or abstaining) both at or below the reference's;
* at 20 ms, an abstaining learner never above the reference on J1 or J2: on every seed and every
  column, against the reference at the same delay and column.

The reference is the benchmark's sample LQG where the jobs scored it (a 20-story layout), else the
project's LQG.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import stats
from ..files import write_text_atomic
from . import cli
from . import frame as F
from .labels import BASES, REFERENCES, short
from .tables import csv_text, interval, table_lines

STUDY = "building_study"
# J7-J10 exist only for a yielding plant (env=building_yielding); a table without them skips them.
CRITERIA = ("J1", "J2", "J3", "J4", "J5", "J6", "J7", "J8", "J9", "J10", "J11", "J12", "J13", "J14")
HEADLINE = ("J1", "J2")  # the goals' criteria: peak drift ratio, peak absolute acceleration
SAMPLE = "sample_lqg"  # the benchmark's sample controller (baselines.sample_lqg), where the jobs scored it
BASELINES = (SAMPLE, "lqg", "lqr_full_state", "lqr_hindsight")
REFERENCE_NAMES = {SAMPLE: "the sample LQG", "lqg": "the project's LQG"}  # the goals' wording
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
    # nanmax: J8 and J9 are nan where the uncontrolled frame stays elastic (nothing to normalise by).
    return {k: np.array([np.nanmax(sel.value) for _, sel in held[held.metric == k].groupby("seed", sort=False)],
                        dtype=np.float64) for k in CRITERIA if (held.metric == k).any()}


def acting_text(rows, delay: float, base: str | None) -> str:
    """How often the abstaining policy acts at ``delay``, in words: a residual corrects its base law,
    anything else commands a force."""
    acting = F.select(rows, delay=delay, policy="abstaining", metric="acting_fraction", protocol="held_out")
    fractions = [np.mean(sel.value.to_numpy()) for _, sel in acting.groupby("seed", sort=False)]
    percent = 100 * np.mean(fractions) if fractions else np.nan
    base = BASES.get(base, base) if base else ""
    if percent == 0:
        return (f"it never corrects the {base} (every run chose never to correct on validation, so it is the {base})"
                if base else "it never commands a force (every run chose never to act on validation)")
    share = f"{percent:.1f}" if percent >= 0.1 else f"{percent:.2g}"  # a rare action must not read as 0.0
    return f"it corrects the {base} at {share} % of the steps" if base else \
        f"it commands a force at {share} % of the steps"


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
                            for k in CRITERIA if len(sel := base[base.metric == k])
                            for v in [float(np.nanmax(sel.value))]]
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
    present = [k for k in CRITERIA if any(r["criterion"] == k for r in here)]
    return table_lines(["criterion (max over records)", *labels],
                       [[k, *(_cell(next((r for r in here if r["label"] == lab and r["criterion"] == k), None))
                              for lab in labels)] for k in present])


def reference_of(all_rows: list[dict]) -> str:
    """The controller the goals compare with: the benchmark's sample LQG where the jobs scored it,
    else the project's LQG."""
    return SAMPLE if any(r["job"] == SAMPLE for r in all_rows) else "lqg"


def _reference_cell(all_rows, name: str, delay: float, criterion: str):
    return next((r["mean"] for r in all_rows
                 if r["job"] == name and r["delay"] == delay and r["criterion"] == criterion), None)


def _per_column(table, delay: float, criterion: str, **where) -> dict:
    """``{(seed, column): value}`` of one criterion on the held-out columns."""
    sel = F.select(table, delay=delay, protocol="held_out", metric=criterion, **where)
    return {(seed, record): float(v) for seed, record, v in zip(sel.seed, sel.record, sel.value)}


def matches_line(all_rows: list[dict], reference: str, name: str, table, runs: dict) -> str:
    """At 0 ms: is there a learner whose J1 and J2 (each its maximum over the columns, mean over
    seeds) are both at or below the reference's?"""
    d0 = GOAL_DELAYS["matches_lqg"]
    ref = {k: _reference_cell(all_rows, reference, d0, k) for k in HEADLINE}
    head = f"- **At {d0 * 1000:g} ms, the best learner's J1 and J2 both at or below {name}'s:**"
    cells = {}
    for r in all_rows:
        if r.get("block") and r["delay"] == d0 and r["criterion"] in HEADLINE:
            cells.setdefault((r["job"], r["block"], r["label"]), {})[r["criterion"]] = r
    if None in ref.values() or not cells:
        return f"{head} not run (no learner or {name} row at that delay)."
    # The best: the smallest of J1 / J1_ref and J2 / J2_ref's larger one (the first of equals).
    (job, block, label), best = min(cells.items(), key=lambda kv: max(kv[1][k]["mean"] / ref[k] for k in HEADLINE))
    met = all(best[k]["mean"] <= ref[k] for k in HEADLINE)
    parts = "; ".join(f"{k} {interval(best[k]['mean'], best[k]['low'], best[k]['high']).format(3)} "
                      f"(worst seed {best[k]['worst']:.3f}) against {ref[k]:.3f}" for k in HEADLINE)
    how = f"; {acting_text(F.select(table, job=job), d0, runs[job].get('residual_base'))}" if block == "abstaining" else ""
    short_of = [k for k in HEADLINE if best[k]["mean"] > ref[k]]
    why = f" Short on {', '.join(short_of)}." if short_of else ""
    return f"{head} {'yes' if met else '**no**'}: {label}: {parts}{how}.{why}"


def no_harm_lines(table, runs: dict, reference: str, name: str) -> list[str]:
    """At 20 ms: each abstaining learner against the reference on every seed and column."""
    d20 = GOAL_DELAYS["no_harm"]
    abstaining = [job for job in runs if len(F.select(table, job=job, policy="abstaining", delay=d20))]
    if not abstaining:
        return [f"- **At {d20 * 1000:g} ms, an abstaining learner never above {name} on J1 or J2:** not run."]
    lines = []
    for job in abstaining:
        mine = F.select(table, job=job)
        label = label_of(job, runs[job], "abstaining")
        worst, missing = {}, False
        for k in HEADLINE:
            ref = _per_column(F.select(table, method=reference), d20, k)
            ref = {column: v for (_, column), v in ref.items()}
            learned = _per_column(mine, d20, k, policy="abstaining")
            if not ref or any(column not in ref for _, column in learned):
                missing = True
                break
            # The largest excess over the reference in any seed and column (> 0: above it somewhere).
            worst[k] = max(((v - ref[column], seed, column) for (seed, column), v in learned.items()),
                           key=lambda excess: excess[0])  # the first of equals, in seed order
        if missing:
            lines.append(f"- **At {d20 * 1000:g} ms, {label} never above {name} on J1 or J2:** not run "
                         f"(no {name} row on every column at {d20 * 1000:g} ms).")
            continue
        above = [k for k in HEADLINE if worst[k][0] > 0]
        detail = "; ".join(f"{k}: largest excess {worst[k][0]:+.4f} (seed {worst[k][1]}, {worst[k][2]})"
                           for k in HEADLINE)
        lines.append(f"- **At {d20 * 1000:g} ms, {label} never above {name} on J1 or J2** (every seed and "
                     f"record x intensity): {'yes' if not above else '**no**'}: {detail}; "
                     f"{acting_text(mine, d20, runs[job].get('residual_base'))}.")
    return lines


def goal_lines(table, runs: dict, all_rows: list[dict]) -> list[str]:
    reference = reference_of(all_rows)
    name = REFERENCE_NAMES[reference]
    return [matches_line(all_rows, reference, name, table, runs), *no_harm_lines(table, runs, reference, name)]


def _rows_text(building: dict) -> str:
    """What the report says of the plant and its reference rows."""
    if "plant" in building:  # env=building_yielding
        return (f"Plant: the benchmark's {building['plant']}; the learners train on it and are scored on it, the "
                "uncontrolled frame and the benchmark's sample LQG are simulated in float64 on the same frame (the "
                "sample LQG designed once on the linear preset, as the benchmark's, with its sensor noise and "
                "converters, its commands delayed like every command). J7-J10 are the frame's ductility, energy "
                "and plastic-connection criteria; J8 and J9 skip the cases where the uncontrolled frame stays "
                "elastic.")
    return ("The project's LQG and the full-state LQR are designed for each delay, noise-free; the benchmark's "
            "sample LQG (where shown) is designed once, as the benchmark's, and runs with its sensor noise and "
            "converters, its commands delayed like every command.")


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
             + _rows_text(b), "", "## The goals (held out)", "",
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
