"""The safe learner (``agent=safe``) along the delay curve, against the issue's goals and levers.

Its two jobs are one multirun, ``python -m jaxrl_delay -m --config-name safe_learner``
(see ``sweeps/README.md``): the job ``+safe_learner_part=<job>`` (its config:
``sweeps/safe_learner_part/<job>.yaml``) writes ``multirun/safe_learner/<job>/``:

* ``held_out``: ``experiment=delay_curve_held_out agent=safe``, with the delay-shifted target beside
  the one-step one (a lever): trained on a fresh synthetic motion every episode, scored on three
  real records, at the curve's eleven delays;
* ``in_sample_0s``: ``experiment=delay_curve agent=safe`` at 0 s: trained and scored on Lucerne 260.

``python -m jaxrl_delay.analysis.safe_learner [FOLDER ...] [--curve DIR]`` (default: ``multirun/safe_learner``
and the archived ``docs/results/safe_learner``, where they exist) runs nothing: it writes ``FOLDER/safe_learner.md``
and ``FOLDER/safe_learner.png`` from the jobs' ``results.json`` (and, for the state lever, from the delay
curve's ``held_out`` job in ``--curve``, by default the ``delay_curve`` folder beside ``FOLDER``). Every
number is read from the runs. The config's Hydra callback (:class:`Report`) does the same when its
multirun ends.

The goals (final policies, held-out records, mean over seeds): no harm (mean at least -2 %, the
lower end of the 95 % interval at least -5 %), within 5 points of the tuned LQR (a strong causal
baseline: the LQR with the exact predictor, its force price tuned on the training record) at every
delay and at or above it at 0-0.1 s, and at least 90 % in-sample at 0 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import stats
from ..files import write_text_atomic
from . import delay_curve, report
from .delay_curve import ReportCallback, folders_parser, parse_folders, regenerate_command, shown

JOBS = ("held_out", "in_sample_0s")  # the jobs' folders; job X is run by sweeps/safe_learner_part/X.yaml
LABELS = {"one_step": "safe, one-step target", "delay_shifted": "safe, delay-shifted target",
          "filtered": "safe, filtered target", "n_step": "safe, n-step target"}
NO_HARM_MEAN, NO_HARM_LOW, NEAR_LQR, SHORT_DELAY = -2.0, -5.0, 5.0, 0.1


def held_out_by_seed(results: dict, method: str, delay: float, column: str) -> dict[int, float]:
    """Each seed's peak-displacement improvement [%], the mean over the held-out records."""
    evaluations = results["evaluations"]
    held = [r for r, b in evaluations.items() if b["protocol"] == "held_out" and column in b]
    per_record = [report.seed_reductions(results, r, method, delay, column=column) for r in held]
    if not per_record:
        return {}
    return {s: float(np.mean([d[s] for d in per_record])) for s in per_record[0]}


def _interval(values) -> stats.Interval:
    return stats.bootstrap_ci(np.asarray(values, dtype=np.float64), seed=0)


def _ci(iv: stats.Interval) -> str:
    return f"{iv.mean:.1f} [{iv.low:.1f}, {iv.high:.1f}]"


def _delays(results: dict) -> list[float]:
    return list(dict.fromkeys(r["delay_s"] for r in results["runs"]))


def _methods(results: dict) -> list[str]:
    return list(dict.fromkeys(r["method"] for r in results["runs"]))


def tuned_lqr_held_out(results: dict) -> dict[float, float]:
    """The tuned LQR per delay, the mean over the held-out records."""
    return {p["delay_s"]: p["held_out_lqr_tuned"] for p in delay_curve.reference_points(results)
            if "held_out_lqr_tuned" in p}


def goal_rows(results: dict) -> list[dict]:
    """Per (method, delay): the abstaining policy's held-out improvement and each goal's verdict."""
    tuned = tuned_lqr_held_out(results)
    rows = []
    for method in _methods(results):
        for delay in _delays(results):
            iv = _interval(list(held_out_by_seed(results, method, delay, "calibrated").values()))
            raw = _interval(list(held_out_by_seed(results, method, delay, "final").values()))
            lqr = tuned[delay]
            rows.append(dict(method=method, delay_s=delay, calibrated=iv, final=raw, lqr_tuned=lqr,
                             no_harm=iv.mean >= NO_HARM_MEAN and iv.low >= NO_HARM_LOW,
                             near_lqr=iv.mean >= lqr - NEAR_LQR,
                             at_lqr=iv.mean >= lqr if delay <= SHORT_DELAY else None))
    return rows


def _verdict(ok) -> str:
    return "—" if ok is None else ("yes" if ok else "**no**")


def switched_off(results: dict, method: str, delay: float) -> float:
    """The fraction of runs whose validation chose "never act"."""
    block = next(iter(results["evaluations"].values()))
    chosen = np.asarray(block["calibration"]["chosen"])
    idx = [i for i, r in enumerate(results["runs"]) if r["method"] == method and r["delay_s"] == delay]
    return float(np.mean(chosen[idx] == 0))


def goal_table(results: dict) -> list[str]:
    cells = [[LABELS.get(r["method"], r["method"]), f"{r['delay_s']:g}", _ci(r["calibrated"]), _ci(r["final"]),
              f"{r['lqr_tuned']:.1f}", f"{r['calibrated'].mean - r['lqr_tuned']:+.1f}",
              f"{100 * switched_off(results, r['method'], r['delay_s']):.0f}",
              _verdict(r["no_harm"]), _verdict(r["near_lqr"]), _verdict(r["at_lqr"])]
             for r in goal_rows(results)]
    return report.table_lines(["learner", "delay [s]", "abstaining final %", "greedy final %", "tuned LQR %",
                               "abstaining − tuned LQR, pp", "runs switched off %", "no harm",
                               "within 5 pp of the tuned LQR", "at or above the tuned LQR (≤ 0.1 s)"], cells)


def goal_summary(results: dict) -> list[str]:
    rows = goal_rows(results)
    out = []
    for method in _methods(results):
        mine = [r for r in rows if r["method"] == method]
        fails = {k: [f"{r['delay_s']:g}" for r in mine if r[k] is False] for k in ("no_harm", "near_lqr", "at_lqr")}
        out.append(f"- **{LABELS.get(method, method)}**: no harm at {len(mine) - len(fails['no_harm'])} of "
                   f"{len(mine)} delays" + (f" (fails at {', '.join(fails['no_harm'])} s)" if fails["no_harm"] else "")
                   + f"; within 5 pp of the tuned LQR at {len(mine) - len(fails['near_lqr'])} of {len(mine)}"
                   + (f" (not at {', '.join(fails['near_lqr'])} s)" if fails["near_lqr"] else "")
                   + ("; at or above the tuned LQR at every delay up to 0.1 s" if not fails["at_lqr"] else
                      f"; below the tuned LQR at {', '.join(fails['at_lqr'])} s (of 0–0.1 s)") + ".")
    return out + [""]


def _lever_rows(name: str, delays, pairs) -> list[dict]:
    """``pairs(delay) -> [(label, a by seed, b by seed), ...]``: one paired row each."""
    rows = []
    for delay in delays:
        for label, a, b in pairs(delay):
            row = report._paired_row("held-out mean", "held_out", delay, label, "", "", a, b)
            if row:
                rows.append(row | {"lever": name})
    return rows


def lever_rows(results: dict, curve: dict | None) -> list[dict]:
    """Each lever against its base, paired by seed, on the held-out mean of the final policies."""
    delays, methods = _delays(results), _methods(results)
    rows = _lever_rows("abstention (validated margin) vs greedy", delays, lambda d: [
        (LABELS.get(m, m), held_out_by_seed(results, m, d, "calibrated"), held_out_by_seed(results, m, d, "final"))
        for m in methods])
    if {"one_step", "delay_shifted"} <= set(methods):
        rows += _lever_rows("delay-shifted vs one-step target (both abstaining)", delays, lambda d: [
            ("abstaining", held_out_by_seed(results, "delay_shifted", d, "calibrated"),
             held_out_by_seed(results, "one_step", d, "calibrated"))])
    if curve is not None:
        shared = [m for m in methods if m in _methods(curve)]
        rows += _lever_rows("predicted state vs the paper's state (greedy)", delays, lambda d: [
            (LABELS.get(m, m).replace("safe, ", ""), held_out_by_seed(results, m, d, "final"),
             held_out_by_seed(curve, m, d, "final")) for m in shared])
    return rows


def lever_table(rows: list[dict]) -> list[str]:
    if not rows:
        return ["No lever has finished yet.", ""]
    reject = report.holm_by(rows, lambda r: r["lever"])
    cells = [[r["lever"], r["method"], f"{r['delay_s']:g}", f"{r['mean_a']:.1f}", f"{r['mean_b']:.1f}",
              f"{r['mean_difference']:+.1f} [{r['low']:.1f}, {r['high']:.1f}]", str(r["n"]),
              f"{r['p_sign_flip']:.3g}", "yes" if rej else "no"] for r, rej in zip(rows, reject)]
    return report.table_lines(["lever", "target", "delay [s]", "with lever %", "base %", "difference, pp [95 % CI]",
                               "seeds", "p (sign-flip)", "significant after Holm (family: the lever's rows)"], cells)


def in_sample_lines(results: dict) -> list[str]:
    training = next(iter(results["evaluations"]))
    cells = []
    for method in _methods(results):
        for column in ("final", "calibrated"):
            seeds = report.seed_reductions(results, training, method, 0.0, column=column)
            if seeds:
                cells.append([LABELS.get(method, method), column.replace("calibrated", "abstaining"),
                              _ci(_interval(list(seeds.values()))),
                              "yes" if np.mean(list(seeds.values())) >= 90 else "**no**"])
    return report.table_lines(["learner", "policy", "in-sample improvement at 0 s %", "at least 90 %"], cells)


def figure(path: Path, results: dict) -> None:
    """Held-out improvement against delay: abstaining and greedy final policies, the tuned LQR and the clairvoyant bound."""
    plt = report._plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    for i, method in enumerate(_methods(results)):
        for column, style, suffix in (("calibrated", "-", "abstaining"), ("final", ":", "greedy")):
            pts = [(d, _interval(list(held_out_by_seed(results, method, d, column).values()))) for d in _delays(results)]
            x = [d for d, _ in pts]
            ax.plot(x, [iv.mean for _, iv in pts], style, color=f"C{i}", marker="o", ms=3,
                    label=f"{LABELS.get(method, method)} ({suffix})")
            if column == "calibrated":
                ax.fill_between(x, [iv.low for _, iv in pts], [iv.high for _, iv in pts], color=f"C{i}", alpha=0.15)
    references = sorted(delay_curve.reference_points(results), key=lambda p: p["delay_s"])
    bx = [p["delay_s"] for p in references]
    ax.plot(bx, [p["held_out_clairvoyant"] for p in references], color="k", lw=2, label="clairvoyant bound")
    ax.plot(bx, [p["held_out_lqr_tuned"] for p in references], color="k", lw=2, ls="-.", label="tuned LQR (a baseline)")
    ax.axhline(NO_HARM_MEAN, color="r", lw=0.6, ls="--", label="no-harm line (−2 %)")
    delay_curve.delay_axes(ax, "held-out peak displacement improvement [%]")
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(out: Path, curve_dir: Path | None, command: str | None = None) -> Path:
    loaded = {name: report.load_run(out / name) for name in JOBS if (out / name / "results.json").exists()}
    curve_file = curve_dir / "held_out" / "results.json" if curve_dir else None
    curve = report.load_run(curve_file.parent) if curve_file and curve_file.exists() else None
    md = ["# The safe learner under delay (`agent=safe`)", "",
          "Final policies, peak-displacement improvement 100 (1 − controlled / uncontrolled) %, as the mean and "
          "95 % bootstrap interval over seeds of each seed's mean over the held-out records. 'Abstaining' is the "
          "final policy acting only where its advantage over zero force exceeds its validated margin (chosen per "
          "run on synthetic validation motions, 'never act' included); 'greedy' is the same policy without "
          "abstention.", "",
          *([f"Regenerate: `{command}` (finished jobs are read, not rerun).", ""] if command else [])]
    if "held_out" in loaded:
        res = loaded["held_out"]
        figure(out / "safe_learner.png", res)
        md += [f"{res['n_seeds']} seeds, {res['episodes']} episodes per run.", "", "![safe learner](safe_learner.png)",
               "", "## Goals, held out", "", *goal_summary(res), *goal_table(res),
               "## Levers (paired by seed, Holm's correction within each lever)", "",
               *lever_table(lever_rows(res, curve))]
    if "in_sample_0s" in loaded:
        md += ["## In-sample at 0 s (Lucerne 260)", "", *in_sample_lines(loaded["in_sample_0s"])]
    md += ["## Jobs", "", *report.table_lines(["job", "runs", "episodes", "wall time [min]", "env-steps/s"], [
        [n, str(len(r["runs"])), str(r["episodes"]), f"{r['timings']['total_s'] / 60:.1f}",
         f"{r['timings']['env_steps_per_s']:,.0f}"] for n, r in loaded.items()])]
    path = out / "safe_learner.md"
    write_text_atomic(path, "\n".join(md))
    return path


def curve_folder(folder: Path) -> Path:
    """The delay curve's folder beside ``folder`` (its ``held_out`` job is the state lever's base)."""
    return folder.parent / "delay_curve"


def command(folder: Path, curve_dir: Path) -> str:
    """The line that regenerates ``folder``'s jobs and report."""
    args = shown(folder) + ("" if curve_dir == curve_folder(folder) else f" --curve {shown(curve_dir)}")
    return regenerate_command("safe_learner", {"safe_learner": folder}, args)


class Report(ReportCallback):
    """Renders ``safe_learner.md`` when the multirun of ``sweeps/safe_learner.yaml`` ends."""

    def render(self, folder: Path) -> Path:
        return write_report(folder, curve_folder(folder), command(folder, curve_folder(folder)))


def main(argv=None):
    ap = folders_parser(__doc__.splitlines()[0], "safe_learner")
    ap.add_argument("--curve", type=Path, default=None,
                    help="the delay curve's folder (its held_out job is the base of the state lever; "
                         "default: the delay_curve folder beside each FOLDER)")
    args = parse_folders(ap, argv, "safe_learner")
    for folder in args.folders:
        curve = args.curve or curve_folder(folder)
        print(f"report: {write_report(folder, curve, command(folder, curve))}")


if __name__ == "__main__":
    main()
