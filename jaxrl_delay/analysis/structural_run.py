"""A structure's ``results.md`` (and ``paired.csv``), in the paper's layout: uncontrolled, controlled
and improvement for peak displacement, velocity and acceleration, per method and delay, each number
over seeds as the mean and a 95 % bootstrap interval, beside the best of training (selected on the
training record), the chance level (the same selection over as many untrained networks), the model-based
rows and the paper's numbers; rendered from its ``results.csv``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import stats
from ..files import write_text_atomic
from . import frame as F
from .labels import REFERENCES, label
from .paired import paired_rows
from .tables import write_csv

# The paper's Tables 2-4 ("Original" = one-step DQN, "Enhanced" = filtered), in its units:
# displacement cm, velocity m/s, acceleration m/s^2; improvement in percent.
PAPER = {(method, delay): dict(zip(("displacement", "velocity", "acceleration"), values))
         for method, delay, *values in (
    ("one_step", 0.0, (4.39, 4.06, 7.1), (0.91, 0.83, 8.7), (22.97, 16.84, 26.7)),
    ("filtered", 0.0, (4.39, 2.36, 46.1), (0.91, 0.54, 41.0), (22.97, 14.28, 37.8)),
    ("one_step", 5.0, (4.39, 4.24, 3.4), (0.91, 0.85, 6.5), (22.93, 20.0, 12.8)),
    ("filtered", 5.0, (4.39, 3.06, 30.2), (0.91, 0.62, 32.2), (22.93, 16.38, 28.5)),
    ("one_step", 10.0, (4.39, 4.37, 0.41), (0.91, 0.89, 1.81), (22.93, 22.31, 2.70)),
    ("filtered", 10.0, (4.39, 3.15, 28.2), (0.91, 0.66, 26.9), (22.93, 17.65, 23.0)))}
# (label, metric key, display scale, unit)
QUANTITIES = (("Peak Dis.", "displacement", 100.0, "cm"), ("Peak Vel.", "velocity", 1.0, "m/s"),
              ("Peak Acc.", "acceleration", 1.0, "m/s^2"))
LQR_ROWS = ("lqr", "lqr_no_predictor")  # the LQR with and without a predictor: one row per delay
BOUNDS = ("clairvoyant", "lqr_tuned", "lqr_tuned_continuous")  # eval.bounds: peak displacement only
LQR_TO_CLAIRVOYANT = "tuned LQR (0) to clairvoyant (1): final / best"
COLUMNS = (("best", "best"), ("chance", "chance"), ("calibrated", "abstaining"))  # beside the final policy


def is_model_based(method: str) -> bool:
    """The LQR rows, the tuned LQR and the clairvoyant bound: the same in every job that shares the
    structure, records and delays."""
    return method in REFERENCES


def _metric(key: str, acceleration: str) -> str:
    return f"peak_{acceleration}_acceleration" if key == "acceleration" else f"peak_{key}"


def _interval(values) -> stats.Interval:
    return stats.bootstrap_ci(np.asarray(values, dtype=np.float64), seed=0)


def _reference(rows, record, delay, name) -> tuple[float, float] | None:
    """(uncontrolled, controlled) peak displacement of bound ``name``, if the run wrote it."""
    mine = F.select(rows, method=name, record=record, delay=delay)
    if mine.empty:
        return None
    values = dict(zip(mine.metric, mine.value))
    return values["uncontrolled_peak_displacement"], values["peak_displacement"]


def reference_improvement(rows, record, delay, name) -> float | None:
    """The peak-displacement improvement [%] of bound ``name`` at ``delay`` on ``record``, if written."""
    pair = _reference(rows, record, delay, name)
    return None if pair is None else F.improvement(pair[1], pair[0])


def _point(record, protocol, method, delay, label_, unit, u, c, scale) -> dict:
    imp = stats.Interval.point(F.improvement(c, u))
    return dict(record=record, protocol=protocol, method=method, delay_s=delay, quantity=label_, unit=unit,
                uncontrolled=u * scale, controlled=stats.Interval.point(c * scale), improvement=imp, n=1)


def results_rows(rows, acceleration: str, learner: str = "dqn",
                 keys: tuple = ("displacement", "velocity", "acceleration")) -> list[dict]:
    """One row per (record, delay, quantity, method) of one run's table, for the quantities ``keys``:
    the numbers of its results.md."""
    learned = rows[rows.learner != ""]
    out = []
    for record in dict.fromkeys(learned.record):
        protocol = learned.protocol[learned.record == record].iloc[0]
        here = F.select(rows, record=record)
        for delay in F.delays(learned):
            for label_, key, scale, unit in (q for q in QUANTITIES if q[1] in keys):
                metric = _metric(key, acceleration)
                u = float(F.select(here, method="uncontrolled", metric=metric).value.iloc[0])
                for name in LQR_ROWS:
                    c = F.select(here, method=name, delay=delay, metric=metric).value
                    if len(c):
                        out.append(_point(record, protocol, name, delay, label_, unit, u, float(c.iloc[0]), scale))
                if key == "displacement":
                    out += [_point(record, protocol, name, delay, label_, unit, *pair, scale) for name in BOUNDS
                            if (pair := _reference(here, record, delay, name))]
                for method in F.methods(learned):
                    final = F.select(here, method=method, delay=delay, policy="final", metric=metric)
                    row = dict(record=record, protocol=protocol, method=method, delay_s=delay, quantity=label_,
                               unit=unit, uncontrolled=u * scale, controlled=_interval(final.value.to_numpy() * scale),
                               improvement=_interval(final.improvement), n=len(final))
                    for column, policy in COLUMNS:
                        values = F.select(here, method=method, delay=delay, policy=policy, metric=metric).improvement
                        if len(values):
                            row[column] = _interval(values)
                    if key == "displacement":
                        row.update(lqr_to_clairvoyant(here, record, delay, row))
                    if protocol == "in_sample" and learner in ("", "dqn") and (method, delay) in PAPER:
                        row["paper"] = PAPER[(method, delay)][key]  # the paper's numbers are its DQN's
                    out.append(row)
    return out


def lqr_to_clairvoyant(rows, record, delay, row: dict) -> dict:
    """Where the final and best-of improvements sit between the tuned LQR (0) and the clairvoyant
    bound (1); above 0 is above the tuned LQR, which a learner can be; above 1 cannot happen."""
    tuned = reference_improvement(rows, record, delay, "lqr_tuned")
    clairvoyant = reference_improvement(rows, record, delay, "clairvoyant")
    if tuned is None or clairvoyant is None or clairvoyant - tuned <= 1e-9:
        return {}
    return {f"lqr_to_clairvoyant_{column}": (row[column].mean - tuned) / (clairvoyant - tuned)
            for column in ("improvement", "best") if column in row}


def lqr_to_clairvoyant_cell(row: dict) -> str:
    """A row's :data:`LQR_TO_CLAIRVOYANT` cell: ``final / best`` (whichever it has), two decimals."""
    return " / ".join(f"{row[k]:.2f}" for k in ("lqr_to_clairvoyant_improvement", "lqr_to_clairvoyant_best")
                      if k in row)



PROTOCOLS = {"in_sample": "in-sample (trained and scored on this record, the paper's protocol)",
             "training_reference": "a reference draw from the synthetic training distribution (selection record)"}


def markdown_table(rows: list[dict], learner: str = "dqn") -> str:
    out = []
    for record, protocol in dict.fromkeys((r["record"], r["protocol"]) for r in rows):
        sel = [r for r in rows if r["record"] == record]
        abstaining = any("calibrated" in r for r in sel)
        out += [f"\n### {record} — {PROTOCOLS.get(protocol, 'held-out (never used in training or selection)')}\n",
                "| delay [s] | method | quantity | uncontrolled | controlled (final) | improvement % (final) "
                + ("| final, abstaining (validated margin) % " if abstaining else "")
                + f"| best of training % | chance level % | {LQR_TO_CLAIRVOYANT} | paper: unc. / ctrl. / impr. % |",
                "|---|---|---|---|---|---|---|---|---|---|" + ("---|" if abstaining else "")]
        for r in sel:
            paper = " / ".join(f"{v:g}" for v in r["paper"]) if "paper" in r else ""
            cells = [f"{r['delay_s']:g}", label(r["method"], learner), f"{r['quantity']} [{r['unit']}]",
                     f"{r['uncontrolled']:.3g}", r["controlled"].format(3), r["improvement"].format(1),
                     *([r["calibrated"].format(1) if "calibrated" in r else ""] if abstaining else []),
                     *(r[c].format(1) if c in r else "" for c in ("best", "chance")), lqr_to_clairvoyant_cell(r), paper]
            out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def write_structural_report(out_dir: Path, results: dict) -> dict:
    """A structure's ``results.md`` (and ``paired.csv``): the paper's layout, rendered from its results
    table; returns the rows."""
    out_dir = Path(out_dir)
    rows = F.load({out_dir.name: out_dir})
    learner = results.get("learner", "dqn")
    table, paired_ = results_rows(rows, results["acceleration"], learner), paired_rows(rows)
    if paired_:
        write_csv(out_dir / "paired.csv", paired_)
    timings = results["timings"]
    md = [f"# Results: {results['name']}", "",
          f"Structure `{results['structure']}`, training motion `{results['motion']}`, "
          f"{results['n_seeds']} seeds, {results['episodes']} episodes. Means over seeds with 95 % bootstrap "
          "intervals in brackets. Improvement = 100 (1 - controlled / uncontrolled) of the peak. "
          f"Acceleration is the {results['acceleration']} acceleration. "
          "'best of training' is the best greedy evaluation during training, selected on the peak displacement "
          f"of `{results['best_selected_on']}`; 'chance level' is the same selection over as many untrained "
          "networks. LQR rows use the known model (with a predictor through the delay line). On the peak "
          "displacement, the clairvoyant bound is the best force plan for the record known in advance (zero "
          "before the delay, within the force cap: a linear programme), which no causal controller can beat; "
          "the tuned LQR is a strong causal baseline (the LQR with the exact predictor, its force price tuned "
          "per delay on the training record, never below doing nothing there), not a bound. "
          f"'{LQR_TO_CLAIRVOYANT}' places each learner's improvement between the two: 0 = the tuned LQR, "
          "1 = the clairvoyant bound; above 0 is above the tuned LQR.", markdown_table(table, learner)]
    if paired_:
        md += ["## Paired comparisons (final policy, peak displacement reduction, paired by seed)", "",
               *(f"- {p['record']}, delay {p['delay_s']:g} s: {p['summary']}" for p in paired_), ""]
    md.append(f"Wall time {timings['total_s']:.0f} s (training {timings['train_s']:.0f} s at "
              f"{timings['env_steps_per_s']:.0f} env-steps/s).")
    write_text_atomic(out_dir / "results.md", "\n".join(md) + "\n")
    return {"rows": table, "paired": paired_}
