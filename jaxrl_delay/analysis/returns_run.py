"""A gymnax env's ``results.md`` (and ``paired.csv``): greedy returns per delay and method, rendered
from its ``results.csv``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import stats
from ..files import write_text_atomic
from . import frame as F
from .labels import label
from .paired import compare
from .tables import cell, table_lines, write_csv


def returns_summary(frame) -> list[dict]:
    """Per (delay, method): the final, best-of-training and chance-level greedy returns, each a mean
    over seeds with its 95 % bootstrap interval (``frame``: a run's results.csv, for one observation)."""
    learned = frame[(frame.metric == "return") & (frame.learner != "")]
    rows = []
    for delay in dict.fromkeys(learned.delay):
        for method in dict.fromkeys(learned.method):
            sel = learned[(learned.delay == delay) & (learned.method == method)]
            row = {"delay": delay, "method": method, "n": int((sel.policy == "final").sum())}
            for policy in ("final", "best", "chance"):
                values = sel[sel.policy == policy].value.to_numpy()
                if len(values):
                    row[policy] = stats.bootstrap_ci(np.asarray(values, dtype=np.float64), seed=0)
            rows.append(row)
    return rows


def returns_paired(frame, baseline: str = "one_step") -> list[dict]:
    """Each method's final return against ``baseline``'s at the same delay, paired by seed."""
    final = frame[(frame.metric == "return") & (frame.policy == "final") & (frame.learner != "")]
    out = []
    for delay in dict.fromkeys(final.delay):
        at = final[final.delay == delay]
        base = dict(zip(at[at.method == baseline].seed, at[at.method == baseline].value))
        for method in dict.fromkeys(at.method):
            if method == baseline or not base:
                continue
            found = compare(dict(zip(at[at.method == method].seed, at[at.method == method].value)), base, min_seeds=2)
            if found:
                out.append({"delay": delay, "method": method, "baseline": baseline, "n": found["n"],
                            **{k: found[k] for k in ("mean_difference", "low", "high", "p_sign_flip")},
                            "summary": found["comparison"].summary(method, baseline, unit="")})
    return out


def write_returns_report(out_dir: Path, results: dict) -> dict:
    """A gymnax env's ``results.md`` (and ``paired.csv``), rendered from its ``results.csv``."""
    out_dir = Path(out_dir)
    frame = F.load({out_dir.name: out_dir})
    rows, paired = returns_summary(frame), returns_paired(frame)
    if paired:
        write_csv(out_dir / "paired.csv", paired)
    unit, learner = results["delay_unit"], results.get("learner", "dqn")
    lines = [f"# Results: {results['name']}", "",
             f"Env `{results['env']}` under action delays (in env {unit}), agent `{results['agent']}` observing "
             f"`{results['observe']}`, {results['n_seeds']} seeds, {results['env_steps']:,} env steps per run. "
             "Greedy returns: means over seeds with 95 % bootstrap intervals in brackets. 'final' is the policy at "
             "the end of training on the final evaluation episodes; 'best of training' is each seed's best greedy "
             "evaluation during training, selected and reported on the same episodes (in-sample); 'chance level' is "
             "the same selection over as many different untrained networks. Every run plays the same evaluation "
             "episodes (common random numbers).", ""]
    lines += table_lines([f"delay [{unit}]", "method", "final return", "best of training", "chance level"],
                         [[f"{r['delay']:g}", label(r["method"], learner), cell(r.get("final")),
                           cell(r.get("best")), cell(r.get("chance"))] for r in rows])
    if paired:
        lines += ["## Paired comparisons (final return, paired by seed)", ""]
        lines += [f"- delay {p['delay']:g}: {p['summary']}" for p in paired] + [""]
    timings = results["timings"]
    lines.append(f"Wall time {timings['total_s']:.0f} s (training {timings['train_s']:.0f} s at "
                 f"{timings['env_steps_per_s']:.0f} env-steps/s).")
    write_text_atomic(out_dir / "results.md", "\n".join(lines) + "\n")
    return {"rows": rows, "paired": paired}
