"""The safe learner (``agent=safe``) along the delay curve, against its goals and levers.

Its jobs are one multirun, ``python -m jaxrl_delay -m --config-name safe_learner`` (see
``sweeps/README.md``): the job ``+safe_learner_part=<job>`` writes ``multirun/safe_learner/<job>/``.
``python -m jaxrl_delay.analysis.safe_learner [FOLDER ...] [--curve DIR]`` (default:
``multirun/safe_learner`` and the archived ``docs/results/safe_learner``) runs nothing: it writes
``FOLDER/safe_learner.md`` and ``.png`` from the jobs' results (the state lever's base: the delay
curve's ``held_out`` job in ``--curve``, by default the ``delay_curve`` folder beside ``FOLDER``).

The goals (final policies, held-out records, mean over seeds): no harm (mean at least -2 %, the
lower end of the 95 % interval at least -5 %), within 5 points of the tuned LQR (a strong causal
baseline: the LQR with the exact predictor, its force price tuned on the training record) at every
delay and at or above it at 0-0.1 s, and at least 90 % in-sample at 0 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..files import write_text_atomic
from . import cli, curves
from . import frame as F
from .labels import label
from .paired import compare
from .tables import difference, holm_by, jobs_table, table_lines

STUDY = "safe_learner"
NO_HARM_MEAN, NO_HARM_LOW, NEAR_LQR, SHORT_DELAY = -2.0, -5.0, 5.0, 0.1


def name(method: str) -> str:
    return label(method, abstaining=True)


def goal_rows(rows) -> list[dict]:
    """Per (method, delay): the abstaining policy's held-out improvement and each goal's verdict."""
    tuned = curves.references(rows, "held_out")["lqr_tuned"]
    out = []
    for method in F.methods(rows):
        for delay in F.delays(rows):
            iv = curves.interval(curves.seeds(rows, method, delay, "abstaining", "held_out").values())
            margins = F.select(rows, method=method, delay=delay, policy="abstaining", metric="margin")
            margins = margins[margins.record == curves.training_record(rows)].value
            out.append(dict(method=method, delay_s=delay, calibrated=iv, lqr_tuned=tuned[delay],
                            final=curves.interval(curves.seeds(rows, method, delay, "final", "held_out").values()),
                            switched_off=float(np.mean(np.isinf(margins.to_numpy()))),
                            no_harm=iv.mean >= NO_HARM_MEAN and iv.low >= NO_HARM_LOW,
                            near_lqr=iv.mean >= tuned[delay] - NEAR_LQR,
                            at_lqr=iv.mean >= tuned[delay] if delay <= SHORT_DELAY else None))
    return out


def _verdict(ok) -> str:
    return "—" if ok is None else ("yes" if ok else "**no**")


def goal_table(rows) -> list[str]:
    cells = [[name(r["method"]), f"{r['delay_s']:g}", r["calibrated"].format(), r["final"].format(),
              f"{r['lqr_tuned']:.1f}", f"{r['calibrated'].mean - r['lqr_tuned']:+.1f}",
              f"{100 * r['switched_off']:.0f}", _verdict(r["no_harm"]), _verdict(r["near_lqr"]),
              _verdict(r["at_lqr"])] for r in goal_rows(rows)]
    return table_lines(["learner", "delay [s]", "abstaining final %", "greedy final %", "tuned LQR %",
                        "abstaining − tuned LQR, pp", "runs switched off %", "no harm",
                        "within 5 pp of the tuned LQR", "at or above the tuned LQR (≤ 0.1 s)"], cells)


def goal_summary(rows) -> list[str]:
    goals = goal_rows(rows)
    out = []
    for method in F.methods(rows):
        mine = [r for r in goals if r["method"] == method]
        fails = {k: [f"{r['delay_s']:g}" for r in mine if r[k] is False] for k in ("no_harm", "near_lqr", "at_lqr")}
        out.append(f"- **{name(method)}**: no harm at {len(mine) - len(fails['no_harm'])} of "
                   f"{len(mine)} delays" + (f" (fails at {', '.join(fails['no_harm'])} s)" if fails["no_harm"] else "")
                   + f"; within 5 pp of the tuned LQR at {len(mine) - len(fails['near_lqr'])} of {len(mine)}"
                   + (f" (not at {', '.join(fails['near_lqr'])} s)" if fails["near_lqr"] else "")
                   + ("; at or above the tuned LQR at every delay up to 0.1 s" if not fails["at_lqr"] else
                      f"; below the tuned LQR at {', '.join(fails['at_lqr'])} s (of 0–0.1 s)") + ".")
    return out + [""]


def lever_rows(rows, curve=None) -> list[dict]:
    """Each lever against its base, paired by seed, on the held-out mean of the final policies."""
    methods = F.methods(rows)

    def held(source, method, delay, policy):
        return curves.seeds(source, method, delay, policy, "held_out")

    levers = [("abstention (validated margin) vs greedy", lambda d: [
        (label(m), held(rows, m, d, "abstaining"), held(rows, m, d, "final")) for m in methods])]
    if {"one_step", "delay_shifted"} <= set(methods):
        levers.append(("delay-shifted vs one-step target (both abstaining)", lambda d: [
            ("abstaining", held(rows, "delay_shifted", d, "abstaining"), held(rows, "one_step", d, "abstaining"))]))
    if curve is not None:
        levers.append(("predicted state vs the paper's state (greedy)", lambda d: [
            (label(m), held(rows, m, d, "final"), held(curve, m, d, "final")) for m in methods
            if m in F.methods(curve)]))
    return [dict(lever=lever, method=target, delay_s=delay, **p) for lever, pairs in levers for delay in F.delays(rows)
            for target, a, b in pairs(delay) if (p := compare(a, b))]


def lever_table(rows: list[dict]) -> list[str]:
    if not rows:
        return ["No lever has finished yet.", ""]
    cells = [[r["lever"], r["method"], f"{r['delay_s']:g}", f"{r['mean_a']:.1f}", f"{r['mean_b']:.1f}",
              difference(r), str(r["n"]), f"{r['p_sign_flip']:.3g}",
              "yes" if rej else "no"]
             for r, rej in zip(rows, holm_by(rows, lambda r: r["lever"]))]
    return table_lines(["lever", "target", "delay [s]", "with lever %", "base %", "difference, pp [95 % CI]",
                        "seeds", "p (sign-flip)", "significant after Holm (family: the lever's rows)"], cells)


def in_sample_lines(rows) -> list[str]:
    cells = []
    for method in F.methods(rows):
        for policy in ("final", "abstaining"):
            seeds = curves.seeds(rows, method, 0.0, policy)
            if seeds:
                cells.append([label(method), policy, curves.interval(seeds.values()).format(),
                              "yes" if np.mean(list(seeds.values())) >= 90 else "**no**"])
    return table_lines(["learner", "policy", "in-sample improvement at 0 s %", "at least 90 %"], cells)


def figure(path: Path, rows) -> None:
    """Held-out improvement against delay: abstaining and greedy final policies, the tuned LQR and the
    clairvoyant bound."""
    lines = []
    for i, method in enumerate(F.methods(rows)):
        for policy, style, band in (("abstaining", "-", True), ("final", ":", False)):
            points = {d: curves.seeds(rows, method, d, policy, "held_out") for d in F.delays(rows)}
            name = label(method, abstaining=policy == "abstaining")
            lines.append((name, points, dict(color=f"C{i}", ls=style), band))
    refs = {k: v for k, v in curves.references(rows, "held_out").items() if k in ("lqr_tuned", "clairvoyant")}

    def no_harm(ax):
        ax.axhline(NO_HARM_MEAN, color="r", lw=0.6, ls="--", label="no-harm line (−2 %)")

    curves.figure(path, {"held-out records": {"lines": lines, "references": refs}},
                  "held-out peak displacement improvement [%]", extra=no_harm)


def write_report(out: Path, curve_dir: Path | None, command: str | None = None) -> Path:
    folders = {job: out / job for job in cli.jobs(STUDY)}
    table, runs = F.load(folders), F.summaries(folders)
    curve = F.load({"held_out": curve_dir / "held_out"}) if curve_dir else F.load({})
    md = ["# The safe learner under delay (`agent=safe`)", "",
          "Final policies, peak-displacement improvement 100 (1 − controlled / uncontrolled) %, as the mean and "
          "95 % bootstrap interval over seeds of each seed's mean over the held-out records. 'Abstaining' is the "
          "final policy acting only where its advantage over zero force exceeds its validated margin (chosen per "
          "run on synthetic validation motions, 'never act' included); 'greedy' is the same policy without "
          "abstention.", "",
          *cli.regenerate_lines(command)]
    if "held_out" in runs:
        rows = F.select(table, job="held_out")
        figure(out / "safe_learner.png", rows)
        md += [f"{runs['held_out']['n_seeds']} seeds, {runs['held_out']['episodes']} episodes per run.", "",
               "![safe learner](safe_learner.png)", "", "## Goals, held out", "", *goal_summary(rows),
               *goal_table(rows), "## Levers (paired by seed, Holm's correction within each lever)", "",
               *lever_table(lever_rows(rows, curve if len(curve) else None))]
    if "in_sample_0s" in runs:
        md += ["## In-sample at 0 s (Lucerne 260)", "", *in_sample_lines(F.select(table, job="in_sample_0s"))]
    md += ["## Jobs", "", *jobs_table(runs)]
    path = out / f"{STUDY}.md"
    write_text_atomic(path, "\n".join(md))
    return path


def curve_folder(folder: Path) -> Path:
    """The delay curve's folder beside ``folder`` (its ``held_out`` job is the state lever's base)."""
    return folder.parent / "delay_curve"


def render(folder: Path, args) -> Path:
    """``folder``'s report, with the line that regenerates its jobs and report."""
    curve = args.curve or curve_folder(folder)
    shown = cli.shown(folder) + ("" if curve == curve_folder(folder) else f" --curve {cli.shown(curve)}")
    return write_report(folder, curve, cli.regenerate_command(STUDY, {STUDY: folder}, shown))


Report, main = cli.report(__name__, __doc__, STUDY, render, [("--curve", dict(
    type=Path, default=None, help="the delay curve's folder (its held_out job is the base of the state lever; "
                                  "default: the delay_curve folder beside each FOLDER)"))])


if __name__ == "__main__":
    main()
