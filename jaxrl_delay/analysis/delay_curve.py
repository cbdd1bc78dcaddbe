"""The delay curve: how much each learner controls at each delay from 0 to 10 s, beside the tuned LQR and the clairvoyant bound.

Its four jobs are one multirun, ``python -m jaxrl_delay -m --config-name delay_curve``
(see ``sweeps/README.md``): the job ``+delay_curve_part=<job>`` (its config:
``sweeps/delay_curve_part/<job>.yaml``) writes ``multirun/delay_curve/<job>/``:

* ``in_sample``: ``experiment=delay_curve`` (paper_matched, trained and scored on Lucerne 260),
  one-step, delay-shifted n-step and filtered DQN, all delays in one program;
* ``in_sample_predicted``: the same with ``agent=delay_predicted`` (the predicted-state learner
  observes two more inputs, so it is its own program);
* ``held_out`` and ``held_out_predicted``: ``experiment=delay_curve_held_out`` (trained on a fresh
  synthetic motion every episode, scored on three real records never used in training).

``python -m jaxrl_delay.analysis.delay_curve [FOLDER ...]`` (default: ``multirun/delay_curve`` and the
archived ``docs/results/delay_curve``, where they exist) runs nothing: it writes ``FOLDER/delay_curve.md``,
``FOLDER/delay_curve.csv`` and ``FOLDER/delay_curve.png`` from the jobs' ``results.json`` files only,
so every number is read from the runs. The config's Hydra callback (:class:`Report`) does the same
when its multirun ends.

Held-out numbers are means over the held-out records of each seed's improvement, then over seeds.
"""

from __future__ import annotations

import argparse
import csv
import io
import os
from pathlib import Path

import numpy as np
from hydra.experimental.callback import Callback

from .. import stats
from ..files import write_text_atomic
from . import report

ROOT = Path(__file__).resolve().parents[2]  # the repository (analysis/ -> jaxrl_delay/ -> root)
SWEEPS = Path(__file__).resolve().parents[1] / "sweeps"  # the packaged sweeps and studies (jaxrl_delay/sweeps)
# The jobs' folders; job X is run by sweeps/delay_curve_part/X.yaml (+delay_curve_part=X).
JOBS = ("in_sample", "in_sample_predicted", "held_out", "held_out_predicted")
LABELS = {"one_step": "one-step DQN", "delay_shifted": "delay-shifted n-step DQN", "filtered": "filtered DQN",
          "predicted": "predicted-state DQN (one-step)"}


def shown(path: Path) -> str:
    """``path`` as a command run from the repository root spells it."""
    path = Path(os.path.abspath(path))
    return os.path.relpath(path, ROOT) if path.is_relative_to(ROOT) else str(path)


ARCHIVE = ROOT / "docs" / "results"  # the archived runs: docs/results/<study>


def default_folders(study: str) -> list[Path]:
    """The folder a study's multirun writes (``multirun/<study>``) and its archived run
    (``docs/results/<study>``), those that exist."""
    return [p for p in (ROOT / "multirun" / study, ARCHIVE / study) if p.is_dir()]


def regenerate_command(module: str, jobs: dict[str, Path], report_args: str) -> str:
    """The shell line that runs every job of the studies in ``jobs`` (``{study: the folder its
    multirun writes}``, one multirun each, ``sweeps/<study>.yaml``; finished jobs are read, not rerun)
    and then renders ``module``'s report."""
    runs = [f"python -m jaxrl_delay -m --config-name {study} hydra.sweep.dir={shown(folder)}"
            for study, folder in jobs.items()]
    return "; ".join([*runs, f"python -m jaxrl_delay.analysis.{module} {report_args}"])


def folders_parser(description: str, study: str) -> argparse.ArgumentParser:
    """The command line shared by the report renderers: the run folders to render."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("folders", nargs="*", type=Path,
                    help=f"run folders (default: multirun/{study} and docs/results/{study}, where they exist)")
    return ap


def parse_folders(ap: argparse.ArgumentParser, argv, study: str):
    args = ap.parse_args(argv)
    args.folders = args.folders or default_folders(study)
    if not args.folders:
        ap.error(f"no run folder: neither multirun/{study} nor docs/results/{study} exists "
                 "(sweeps/README.md runs the jobs)")
    for folder in args.folders:
        if not folder.is_dir():
            ap.error(f"{folder}: not a folder")
    return args


class ReportCallback(Callback):
    """A Hydra callback that renders a report into the sweep folder when a multirun ends (it reads
    the finished jobs only). Subclasses set :meth:`render`."""

    def render(self, folder: Path) -> Path:
        raise NotImplementedError

    def on_multirun_end(self, config, **kwargs) -> None:
        try:
            print(f"report: {self.render(Path(config.hydra.sweep.dir))}")
        except (OSError, KeyError, ValueError) as err:
            print(f"report not written: {err!r}")


def _improvement(block: dict, column: str, index) -> np.ndarray:
    u = block["uncontrolled"]["peak_displacement"]
    return 100 * (1 - np.asarray(block[column]["peak_displacement"], dtype=np.float64)[index] / u)


def learner_points(results: dict, predicted: bool) -> list[dict]:
    """One point per (method, delay): final, best-of and chance improvements of the peak
    displacement, in-sample on the training record and held out (mean over the held-out records)."""
    runs = results["runs"]
    evaluations = results["evaluations"]
    training = next(iter(evaluations))
    held_out = [r for r, b in evaluations.items() if b["protocol"] == "held_out"]
    points = []
    for method in dict.fromkeys(r["method"] for r in runs):
        for delay in dict.fromkeys(r["delay_s"] for r in runs):
            idx = [i for i, r in enumerate(runs) if r["method"] == method and r["delay_s"] == delay]
            point = {"method": "predicted" if predicted else method, "delay_s": delay,
                     "protocol": results.get("protocol", evaluations[training]["protocol"])}
            block = evaluations[training]
            for column in ("final", "calibrated", "best", "chance"):
                if column in block:
                    point[column] = _improvement(block, column, idx)
            for column in ("final", "calibrated"):
                if held_out and column in evaluations[held_out[0]]:
                    point[f"held_out_{column}"] = np.mean([_improvement(evaluations[r], column, idx)
                                                           for r in held_out], axis=0)
            points.append(point)
    return points


def reference_points(results: dict) -> list[dict]:
    """The clairvoyant bound and the tuned LQR per delay: on the training record, and the mean over the
    held-out records."""
    evaluations = results["evaluations"]
    training = next(iter(evaluations))
    held_out = [r for r, b in evaluations.items() if b["protocol"] == "held_out"]
    points = []
    for delay in dict.fromkeys(r["delay_s"] for r in results["runs"]):
        pair = report.lqr_and_clairvoyant(evaluations[training], delay)
        if pair is None:
            continue
        point = {"delay_s": delay, "lqr_tuned": pair[0], "clairvoyant": pair[1]}
        if held_out:
            pairs = np.array([report.lqr_and_clairvoyant(evaluations[r], delay) for r in held_out])
            point.update(held_out_lqr_tuned=float(pairs[:, 0].mean()), held_out_clairvoyant=float(pairs[:, 1].mean()))
        points.append(point)
    return points


def _summary(values) -> tuple[float, float, float]:
    ci = stats.bootstrap_ci(np.asarray(values, dtype=np.float64), seed=0)
    return ci.mean, ci.low, ci.high


def delay_marks(delays, means) -> tuple[float | None, float | None]:
    """(the largest delay up to which the improvement keeps at least half of its delay-0 value,
    the smallest delay at which it falls below 0); None where there is no such delay."""
    order = np.argsort(delays)
    delays, means = np.asarray(delays, dtype=float)[order], np.asarray(means, dtype=float)[order]
    half = None
    if delays[0] == 0.0 and means[0] > 0:
        for d, m in zip(delays, means):
            if m < 0.5 * means[0]:
                break
            half = float(d)
    below = next((float(d) for d, m in zip(delays, means) if m < 0), None)
    return half, below


def load(out: Path) -> dict:
    return {name: report.load_run(out / name) for name in JOBS if (out / name / "results.json").exists()}


def curve_points(loaded: dict) -> tuple[dict, dict]:
    """``({protocol: [learner points]}, {protocol: [reference points]})`` from the finished jobs."""
    learners, bounds = {}, {}
    for name, results in loaded.items():
        protocol = "held_out" if name.startswith("held_out") else "in_sample"
        learners.setdefault(protocol, []).extend(learner_points(results, name.endswith("predicted")))
        if not name.endswith("predicted"):
            bounds[protocol] = reference_points(results)
    return learners, bounds


def marks_table(learners: dict) -> list[list[str]]:
    rows = []
    for protocol, key in (("held_out", "held_out_final"), ("in_sample", "final")):
        for method in dict.fromkeys(p["method"] for p in learners.get(protocol, [])):
            pts = [p for p in learners[protocol] if p["method"] == method and key in p]
            if not pts:
                continue
            means = [float(np.mean(p[key])) for p in pts]
            half, below = delay_marks([p["delay_s"] for p in pts], means)
            zero = next((m for p, m in zip(pts, means) if p["delay_s"] == 0.0), float("nan"))
            rows.append([protocol.replace("_", "-"), LABELS.get(method, method), f"{zero:.1f}",
                         "—" if half is None else f"{half:g}", "—" if below is None else f"{below:g}"])
    return rows


def marks_lines(learners: dict) -> list[str]:
    """The where-each-learner-stops table (:func:`marks_table`) as Markdown lines."""
    return report.table_lines(["protocol", "learner", "improvement at 0 s %", "largest delay keeping ≥ half of it [s]",
                               "smallest delay below 0 [s]"], marks_table(learners))


def write_csv_rows(learners: dict, bounds: dict) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["protocol", "method", "delay_s", "column", "mean", "low", "high", "n"])
    for protocol, pts in learners.items():
        for p in pts:
            for column in ("final", "calibrated", "best", "chance", "held_out_final", "held_out_calibrated"):
                if column in p:
                    w.writerow([protocol, p["method"], p["delay_s"], column, *(f"{v:.4g}" for v in _summary(p[column])),
                                len(p[column])])
    for protocol, pts in bounds.items():
        for b in pts:
            for column in ("lqr_tuned", "clairvoyant", "held_out_lqr_tuned", "held_out_clairvoyant"):
                if column in b:
                    w.writerow([protocol, "reference", b["delay_s"], column, f"{b[column]:.4g}", "", "", 1])
    return buf.getvalue()


def delay_axes(ax, ylabel: str) -> None:
    """Improvement against delay: a symlog delay axis that still shows 0, the zero line, and the
    improvement cut at -150 % (harm beyond that is off the chart, not off the table)."""
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xscale("symlog", linthresh=0.01)
    ax.set_xlim(left=0.0)
    ax.set_ylim(bottom=max(-150.0, ax.get_ylim()[0]), top=105)
    ax.set_xlabel("delay [s] (symlog)")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)


def figure(path: Path, learners: dict, bounds: dict) -> None:
    """Improvement against delay (symlog axis: 0 is shown), one panel per protocol."""
    plt = report._plt()
    panels = [("in_sample", "final", "in-sample (Lucerne 260)"), ("held_out", "held_out_final", "held-out records")]
    panels = [p for p in panels if p[0] in learners]
    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 4.4), squeeze=False)
    for ax, (protocol, key, title) in zip(axes[0], panels):
        for i, method in enumerate(dict.fromkeys(p["method"] for p in learners[protocol])):
            pts = sorted((p for p in learners[protocol] if p["method"] == method), key=lambda p: p["delay_s"])
            x = [p["delay_s"] for p in pts]
            columns = ((key, "-"), ("best", "--")) if protocol == "in_sample" else ((key, "-"),)
            for column, style in columns:
                if all(column in p for p in pts):
                    m, lo, hi = np.array([_summary(p[column]) for p in pts]).T
                    label = LABELS.get(method, method) + (" (best of training)" if column == "best" else "")
                    ax.plot(x, m, style, color=f"C{i}", marker="o", ms=3, label=label)
                    ax.fill_between(x, lo, hi, color=f"C{i}", alpha=0.15)
        chance = sorted((p for p in learners[protocol] if protocol == "in_sample" and "chance" in p
                         and p["method"] == "one_step"), key=lambda p: p["delay_s"])
        if chance:
            ax.plot([p["delay_s"] for p in chance], [np.mean(p["chance"]) for p in chance], ":", color="0.4",
                    label="chance level (best of untrained networks)")
        b = sorted(bounds.get(protocol, []), key=lambda p: p["delay_s"])
        prefix = "held_out_" if protocol == "held_out" else ""
        if b:
            bx = [p["delay_s"] for p in b]
            ax.plot(bx, [p[prefix + "clairvoyant"] for p in b], color="k", lw=2, label="clairvoyant bound")
            ax.plot(bx, [p[prefix + "lqr_tuned"] for p in b], color="k", lw=2, ls="-.", label="tuned LQR (a baseline)")
        delay_axes(ax, "peak displacement improvement [%]")
        ax.set_title(title)
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_curve(out: Path, command: str | None = None) -> Path:
    """``out/delay_curve.md`` (+ ``.csv``, ``.png``) from every finished job."""
    loaded = load(out)
    learners, bounds = curve_points(loaded)
    write_text_atomic(out / "delay_curve.csv", write_csv_rows(learners, bounds))
    if learners:
        figure(out / "delay_curve.png", learners, bounds)
    minutes = {name: r["timings"]["total_s"] / 60 for name, r in loaded.items()}
    md = ["# The delay curve", "",
          "Peak-displacement improvement, 100 (1 − controlled / uncontrolled) %, of each learner's final policy "
          "at each delay, beside the clairvoyant bound (the best force plan for the record known in advance, "
          "which no causal controller can beat) and the tuned LQR, a strong causal baseline (the LQR with the "
          "exact predictor, its force price tuned per delay on the training record). Held-out numbers are the "
          "mean over the held-out records of each seed, then over seeds.", "",
          *([f"Regenerate: `{command}` (finished jobs are read, not rerun).", ""] if command else []),
          "![delay curve](delay_curve.png)", "",
          "## Where each learner stops helping", "",
          *marks_lines(learners),
          "## Jobs", "",
          *report.table_lines(["job", "runs", "episodes", "wall time [min]", "env-steps/s"],
                  [[n, str(len(r["runs"])), str(r["episodes"]), f"{minutes[n]:.1f}",
                    f"{r['timings']['env_steps_per_s']:,.0f}"] for n, r in loaded.items()]),
          f"Every number per delay: [`delay_curve.csv`](delay_curve.csv). Total job time {sum(minutes.values()):.1f} min.",
          ""]
    path = out / "delay_curve.md"
    write_text_atomic(path, "\n".join(md))
    return path


def command(folder: Path) -> str:
    """The line that regenerates ``folder``'s jobs and report."""
    return regenerate_command("delay_curve", {"delay_curve": folder}, shown(folder))


class Report(ReportCallback):
    """Renders ``delay_curve.md`` when the multirun of ``sweeps/delay_curve.yaml`` ends."""

    def render(self, folder: Path) -> Path:
        return write_curve(folder, command(folder))


def main(argv=None):
    args = parse_folders(folders_parser(__doc__.splitlines()[0], "delay_curve"), argv, "delay_curve")
    for folder in args.folders:
        print(f"report: {write_curve(folder, command(folder))}")


if __name__ == "__main__":
    main()
