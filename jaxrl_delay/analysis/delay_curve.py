"""The delay curve: each learner's improvement at each delay from 0 to 10 s, beside the tuned LQR and the bound.

Its jobs are one multirun, ``python -m jaxrl_delay -m --config-name delay_curve`` (see
``sweeps/README.md``): the job ``+delay_curve_part=<job>`` (``sweeps/delay_curve_part/<job>.yaml``)
writes ``multirun/delay_curve/<job>/``. ``python -m jaxrl_delay.analysis.delay_curve [FOLDER ...]``
(default: ``multirun/delay_curve`` and the archived ``docs/results/delay_curve``, where they exist)
runs nothing: it writes ``FOLDER/delay_curve.md``, ``.csv`` and ``.png`` from the jobs' results
only. The config's Hydra callback (:class:`Report`) does the same when its multirun ends.

Held-out numbers are means over the held-out records of each seed's improvement, then over seeds.
"""

from __future__ import annotations

from pathlib import Path

from ..files import write_text_atomic
from . import cli, curves
from . import frame as F
from .labels import label
from .tables import csv_text, jobs_table

STUDY = "delay_curve"
COLUMNS = (("final", "final", "training"), ("calibrated", "abstaining", "training"), ("best", "best", "training"),
           ("chance", "chance", "training"), ("held_out_final", "final", "held_out"),
           ("held_out_calibrated", "abstaining", "held_out"))  # (column, policy, scope)


def learners(table) -> dict[str, list[dict]]:
    """``{protocol: [{label, job, points: {column: {delay: {seed: value}}}}]}``, one per job x method:
    the held-out protocol where a job has held-out records."""
    out: dict[str, list[dict]] = {}
    for job in dict.fromkeys(table.job):
        rows = F.select(table, job=job)
        protocol = "held_out" if curves.held_out(rows) else "in_sample"
        observe = rows.observe.iloc[0]
        for method in F.methods(rows):
            points = {}
            for column, policy, scope in COLUMNS:
                if scope == "held_out" and protocol != "held_out":
                    continue
                by_delay = {d: curves.seeds(rows, method, d, policy, scope) for d in F.delays(rows)}
                if all(by_delay.values()):
                    points[column] = by_delay
            name = label(method, observe=observe) if observe == "paper" else label("one_step", observe=observe)
            key = method if observe == "paper" else observe  # the CSV's method column
            out.setdefault(protocol, []).append(dict(label=name, job=job, method=key, points=points))
    return out


def bounds(table) -> dict[str, dict]:
    """``{protocol: {reference: {delay: value}}}`` from the jobs that wrote references (the first per protocol)."""
    out: dict[str, dict] = {}
    for job in dict.fromkeys(table.job):
        rows = F.select(table, job=job)
        protocol = "held_out" if curves.held_out(rows) else "in_sample"
        refs = {k: v for k, v in curves.references(rows).items() if k in ("lqr_tuned", "clairvoyant")}
        if protocol == "held_out":
            refs.update({f"held_out_{k}": v for k, v in curves.references(rows, "held_out").items()
                         if k in ("lqr_tuned", "clairvoyant")})
        if refs and protocol not in out:
            out[protocol] = refs
    return out


def marks(found: dict) -> list[tuple[str, str, dict]]:
    return [(protocol, c["label"], c["points"][key]) for protocol, key in (("held_out", "held_out_final"),
                                                                            ("in_sample", "final"))
            for c in found.get(protocol, []) if key in c["points"]]


def csv_rows(found: dict, refs: dict) -> list[list]:
    rows = []
    for protocol, cs in found.items():
        for c in cs:
            for delay in dict.fromkeys(d for p in c["points"].values() for d in p):
                for column, _, _ in COLUMNS:
                    if column in c["points"]:
                        iv = curves.interval(c["points"][column][delay].values())
                        rows.append([protocol, c["method"], delay, column, *(f"{v:.4g}" for v in
                                                                           (iv.mean, iv.low, iv.high)), iv.n])
    for protocol, by_name in refs.items():
        for delay in dict.fromkeys(d for v in by_name.values() for d in v):
            for name, values in by_name.items():
                rows.append([protocol, "reference", delay, name, f"{values[delay]:.4g}", "", "", 1])
    return rows


def panels(found: dict, refs: dict) -> dict[str, dict]:
    """The figure: in-sample final (and best of training, dashed), held-out final, the references."""
    out = {}
    for protocol, key, title in (("in_sample", "final", "in-sample (Lucerne 260)"),
                                 ("held_out", "held_out_final", "held-out records")):
        if protocol not in found:
            continue
        lines = []
        for i, c in enumerate(found[protocol]):
            lines.append((c["label"], c["points"][key], dict(color=f"C{i}"), True))
            if protocol == "in_sample" and "best" in c["points"]:
                lines.append((f"{c['label']} (best of training)", c["points"]["best"], dict(color=f"C{i}", ls="--"),
                              True))
            if protocol == "in_sample" and c["method"] == "one_step" and "chance" in c["points"]:
                lines.append(("chance level (best of untrained networks)", c["points"]["chance"],
                              dict(color="0.4", ls=":"), False))
        prefix = "held_out_" if protocol == "held_out" else ""
        mine = {k.removeprefix(prefix): v for k, v in refs.get(protocol, {}).items() if k.startswith(prefix)}
        out[title] = {"lines": lines, "references": mine}
    return out


def write_curve(out: Path, command: str | None = None) -> Path:
    """``out/delay_curve.md`` (+ ``.csv``, ``.png``) from every finished job."""
    folders = {job: out / job for job in cli.jobs(STUDY)}
    table, runs = F.load(folders), F.summaries(folders)
    found, refs = learners(table), bounds(table)
    write_text_atomic(out / f"{STUDY}.csv", csv_text(["protocol", "method", "delay_s", "column", "mean", "low",
                                                      "high", "n"], csv_rows(found, refs)))
    if found:
        curves.figure(out / f"{STUDY}.png", panels(found, refs))
    minutes = {name: r["timings"]["total_s"] / 60 for name, r in runs.items()}
    md = ["# The delay curve", "",
          "Peak-displacement improvement, 100 (1 − controlled / uncontrolled) %, of each learner's final policy "
          "at each delay, beside the clairvoyant bound (the best force plan for the record known in advance, "
          "which no causal controller can beat) and the tuned LQR, a strong causal baseline (the LQR with the "
          "exact predictor, its force price tuned per delay on the training record). Held-out numbers are the "
          "mean over the held-out records of each seed, then over seeds.", "",
          *cli.regenerate_lines(command),
          "![delay curve](delay_curve.png)", "", "## Where each learner stops helping", "",
          *curves.marks_lines(marks(found)), "## Jobs", "", *jobs_table(runs),
          "Every number per delay: [`delay_curve.csv`](delay_curve.csv). "
          f"Total job time {sum(minutes.values()):.1f} min.",
          ""]
    path = out / f"{STUDY}.md"
    write_text_atomic(path, "\n".join(md))
    return path


def render(folder: Path, args) -> Path:
    """``folder``'s report, with the line that regenerates its jobs and report."""
    return write_curve(folder, cli.regenerate_command(STUDY, {STUDY: folder}, cli.shown(folder)))


Report, main = cli.report(__name__, __doc__, STUDY, render)


if __name__ == "__main__":
    main()
