"""The continuous delay curve: SAC and TD3 on the structure with a continuous force, at every delay.

Its jobs are one multirun, ``python -m jaxrl_delay -m --config-name continuous_curve``
(see ``sweeps/README.md``): the job ``+continuous_curve_part=<job>`` (its config:
``sweeps/continuous_curve_part/<job>.yaml``) writes ``multirun/continuous_curve/<job>/``:

* ``<protocol>_sac``, ``<protocol>_td3``: the plain learners (``experiment=continuous_curve`` in-sample,
  ``experiment=continuous_curve_held_out`` held out), at the delay curve's eleven delays; the plain
  SAC jobs also write the tuned LQR (11 force levels and a continuous, clipped force: a strong causal
  baseline) and the clairvoyant bound;
* ``<protocol>_sac_predicted``, ``<protocol>_td3_predicted``: the same learners observing the Smith
  predictor's state;
* ``held_out_abstaining`` and ``held_out_abstaining_sac``: the abstaining predicted-state TD3 and SAC
  (``agent=td3_safe``, ``agent=sac_safe``), scored by their ``calibrated`` column;
* ``held_out_sac_residual`` and ``held_out_abstaining_sac_residual``: the residual predicted-state SAC
  (``agent=sac_residual``, ``agent=sac_residual_safe``), whose action corrects the tuned LQR's
  continuous law, greedy and abstaining (where it abstains, the LQR acts alone). It starts from the
  controller it is compared with, so the goals name the best learner from scratch beside it.

``python -m jaxrl_delay.analysis.continuous_curve [FOLDER ...] [--dqn DIR]`` (default:
``multirun/continuous_curve`` and the archived ``docs/results/continuous_curve``, where they exist) runs
nothing: it writes ``FOLDER/continuous_curve.md``, ``.csv`` and ``.png`` from the jobs' results only,
beside the DQN delay curve's jobs in ``--dqn`` (by default the ``delay_curve`` folder beside
``FOLDER``; the DQN rows are left out where it does not exist).

The goals (held out, final policies, mean over the held-out records of each seed, then over seeds):
the best continuous learner within 2 pp of the continuous tuned LQR at 0 s and at or above the
11-level tuned LQR at 0-0.1 s; its abstaining version doing no harm at any delay
(a mean of at least -2 % and the lower end of the 95 % interval at least -5 %).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from .. import stats
from ..files import write_text_atomic
from . import delay_curve, report, safe_learner
from .delay_curve import ReportCallback, parse_folders, regenerate_command, shown

STUDY = "continuous_curve"
# The jobs' folders; job X is run by sweeps/continuous_curve_part/X.yaml (+continuous_curve_part=X).
ABSTAINING = ("held_out_abstaining", "held_out_abstaining_sac", "held_out_abstaining_sac_residual")  # TD3, SAC, residual SAC
RESIDUAL = ("held_out_sac_residual", "held_out_abstaining_sac_residual")  # the action corrects the tuned LQR
LEARNERS = ("sac", "sac_predicted", "td3", "td3_predicted")
JOBS = (*(f"held_out_{learner}" for learner in LEARNERS), *ABSTAINING[:2], *RESIDUAL,
        *(f"in_sample_{learner}" for learner in LEARNERS))
# The model-based references: the tuned LQR (a strong causal baseline) and the clairvoyant bound.
REFERENCES = {"lqr_tuned": "tuned LQR, 11 levels (exact predictor, force price tuned on the training record)",
              "lqr_tuned_continuous": "tuned LQR, continuous force (exact predictor, clipped)",
              "clairvoyant": "clairvoyant bound (record known in advance)"}
# The DQN delay curve's jobs shown beside the continuous learners: (job, method, label).
DQN_JOBS = (("{protocol}", "one_step", "one-step DQN (11 levels)"),
            ("{protocol}_predicted", "one_step", "predicted-state DQN (11 levels)"))
SHORT_DELAYS = (0.0, 0.01, 0.02, 0.05, 0.1)  # where the best learner should reach the 11-level tuned LQR
NEAR_CONTINUOUS_LQR = 2.0  # pp below the continuous tuned LQR at 0 s
NO_HARM_MEAN, NO_HARM_LOW = -2.0, -5.0


def protocol_of(job: str) -> str:
    return "held_out" if job.startswith("held_out") else "in_sample"


def label_of(results: dict, job: str) -> str:
    """``SAC``, ``predicted-state TD3``, ``abstaining predicted-state TD3``, ... from the run itself."""
    name = results.get("learner", "dqn").upper()
    if results.get("observe") == "predicted":
        name = f"predicted-state {name}"
    if job in RESIDUAL or results.get("residual_on"):
        name = f"residual {name} (on the tuned LQR)"
    return f"abstaining {name}" if job in ABSTAINING else name


def column_of(job: str) -> str:
    return "calibrated" if job in ABSTAINING else "final"


def _delays(results: dict) -> list[float]:
    return list(dict.fromkeys(r["delay_s"] for r in results["runs"]))


def seed_improvements(results: dict, protocol: str, delay: float, column: str = "final",
                      method: str = "one_step") -> dict[int, float]:
    """Each seed's peak-displacement improvement [%] at ``delay``: on the training record
    (in-sample) or the mean over the held-out records (held out)."""
    if protocol == "held_out":
        return safe_learner.held_out_by_seed(results, method, delay, column)
    return report.seed_reductions(results, next(iter(results["evaluations"])), method, delay, column=column)


def reference_values(results: dict, protocol: str) -> dict[str, dict[float, float]]:
    """``{reference: {delay: improvement %}}`` for the references of :data:`REFERENCES` the run wrote
    (held out: the mean over the held-out records)."""
    evaluations = results["evaluations"]
    records = ([r for r, b in evaluations.items() if b["protocol"] == "held_out"] if protocol == "held_out"
               else [next(iter(evaluations))])
    out: dict[str, dict[float, float]] = {}
    for delay in _delays(results):
        for name in REFERENCES:
            values = [report.reference_improvement(evaluations[r], delay, name) for r in records]
            if values and None not in values:
                out.setdefault(name, {})[delay] = float(np.mean(values))
    return out


def _interval(values) -> stats.Interval:
    return stats.bootstrap_ci(np.asarray(values, dtype=np.float64), seed=0)


def curves(jobs: dict[str, dict], dqn: dict[str, dict]) -> dict[str, list[dict]]:
    """``{protocol: [{label, job, kind, points: {delay: {seed: value}}}]}``: every continuous job,
    then the DQN references."""
    out: dict[str, list[dict]] = {}
    for job, results in jobs.items():
        protocol = protocol_of(job)
        points = {d: seed_improvements(results, protocol, d, column_of(job)) for d in _delays(results)}
        out.setdefault(protocol, []).append(dict(label=label_of(results, job), job=job, kind="continuous",
                                                 abstaining=job in ABSTAINING, residual=job in RESIDUAL,
                                                 points=points))
    for protocol in list(out):
        for pattern, method, label in DQN_JOBS:
            results = dqn.get(pattern.format(protocol=protocol))
            if results is not None:
                points = {d: seed_improvements(results, protocol, d, "final", method) for d in _delays(results)}
                out[protocol].append(dict(label=label, job=pattern.format(protocol=protocol), kind="dqn",
                                          abstaining=False, residual=False, points=points))
    return out


def references_by_protocol(jobs: dict[str, dict]) -> dict[str, dict[str, dict[float, float]]]:
    out: dict[str, dict[str, dict[float, float]]] = {}
    for job, results in jobs.items():
        values = reference_values(results, protocol_of(job))
        if values:
            out.setdefault(protocol_of(job), values)
    return out


def _mean(points: dict, delay: float) -> float:
    values = list(points.get(delay, {}).values())
    return float(np.mean(values)) if values else float("nan")


def best_learner(held_out: list[dict], from_scratch: bool = False) -> dict | None:
    """The greedy continuous learner with the highest held-out mean over the short delays (0-0.1 s);
    ``from_scratch``: among those that learn the whole force (not a residual on the LQR)."""
    candidates = [c for c in held_out if c["kind"] == "continuous" and not c["abstaining"]
                  and not (from_scratch and c.get("residual"))]
    if not candidates:
        return None
    return max(candidates, key=lambda c: np.nanmean([_mean(c["points"], d) for d in SHORT_DELAYS]))


def short_delay_cells(curve: dict, tuned: dict[float, float]) -> str:
    """``0 s: 96.5 vs 93.3 (yes); ...``: a learner's held-out mean against the 11-level tuned LQR at
    each short delay, with its 95 % interval where it does not reach it."""
    cells = []
    for d in SHORT_DELAYS:
        if d not in tuned or not curve["points"].get(d):
            continue
        iv = _interval(list(curve["points"][d].values()))
        verdict = "yes" if iv.mean >= tuned[d] else f"**no**, [{iv.low:.1f}, {iv.high:.1f}]"
        cells.append(f"{d:g} s: {iv.mean:.1f} vs {tuned[d]:.1f} ({verdict})")
    return "; ".join(cells)


def goal_lines(curves_: dict, bounds: dict) -> list[str]:
    """The issue's goals, each with its numbers and a verdict."""
    held = curves_.get("held_out", [])
    b = bounds.get("held_out", {})
    best = best_learner(held)
    if best is None or "lqr_tuned" not in b or "lqr_tuned_continuous" not in b:
        return ["The held-out jobs or their tuned-LQR rows are not finished yet.", ""]
    lines = [f"The best continuous learner held out (the highest mean over 0–0.1 s) is **{best['label']}**"
             + (" (its zero action is the continuous tuned LQR)." if best.get("residual") else "."), ""]
    zero = _interval(list(best["points"][0.0].values()))
    gap = zero.mean - b["lqr_tuned_continuous"][0.0]
    ok = gap >= -NEAR_CONTINUOUS_LQR
    lines.append(f"- **Within {NEAR_CONTINUOUS_LQR:g} pp of the continuous tuned LQR at 0 s:** "
                 f"{'yes' if ok else '**no**'}: {zero.mean:.1f} % [{zero.low:.1f}, {zero.high:.1f}] against "
                 f"{b['lqr_tuned_continuous'][0.0]:.1f} % ({gap:+.1f} pp).")
    lines.append("- **At or above the 11-level tuned LQR at 0–0.1 s:** "
                 + short_delay_cells(best, b["lqr_tuned"]) + ".")
    scratch = best_learner(held, from_scratch=True)
    if scratch is not best:
        lines.append(f"- **The best learner from scratch** (it learns the whole force) is {scratch['label']}: "
                     + short_delay_cells(scratch, b["lqr_tuned"]) + ".")
    # The goal is the best learner's abstaining version; every abstaining job gets its verdict.
    mine = f"abstaining {best['label']}"
    abstaining = sorted((c for c in held if c["abstaining"]), key=lambda c: c["label"] != mine)
    if not any(c["label"] == mine for c in abstaining):
        lines.append(f"- **{mine}:** not run (no abstaining job of the best learner).")
    for c in abstaining:
        fails = []
        for d, by_seed in sorted(c["points"].items()):
            iv = _interval(list(by_seed.values()))
            if not (iv.mean >= NO_HARM_MEAN and iv.low >= NO_HARM_LOW):
                fails.append(f"{d:g} s ({iv.mean:.1f} [{iv.low:.1f}, {iv.high:.1f}])")
        n = len(c["points"])
        role = " (the best learner's)" if c["label"] == mine else ""
        lines.append(f"- **{c['label']}{role} does no harm at every delay** (mean ≥ {NO_HARM_MEAN:g} %, lower 95 % "
                     f"bound ≥ {NO_HARM_LOW:g} %): " + (f"yes, at all {n} delays." if not fails else
                                                         f"**no** at {len(fails)} of {n}: " + ", ".join(fails) + "."))
    return lines + [""]


def curve_table(curves_: list[dict], bounds: dict) -> list[str]:
    """Mean improvement per learner (rows) and delay (columns), the tuned LQR and the clairvoyant bound first."""
    delays = sorted({d for c in curves_ for d in c["points"]})
    rows = [[REFERENCES[name], *(f"{values[d]:.1f}" if d in values else "" for d in delays)]
            for name, values in bounds.items()]
    for c in curves_:
        rows.append([c["label"] + (" (calibrated)" if c["abstaining"] else ""),
                     *(f"{_mean(c['points'], d):.1f}" if c["points"].get(d) else "" for d in delays)])
    return report.table_lines(["learner", *(f"{d:g} s" for d in delays)], rows)


def paired_lines(curves_: dict) -> list[str]:
    """The best continuous learner against the predicted-state DQN, paired by seed, held out."""
    held = curves_.get("held_out", [])
    best = best_learner(held)
    dqn = next((c for c in held if c["kind"] == "dqn" and c["label"].startswith("predicted")), None)
    if best is None or dqn is None:
        return []
    rows = []
    for d in sorted(best["points"]):
        a, b = best["points"][d], dqn["points"].get(d, {})
        seeds = sorted(set(a) & set(b))
        if len(seeds) < 2:
            continue
        comp = stats.paired_comparison([a[s] for s in seeds], [b[s] for s in seeds])
        rows.append([f"{d:g}", f"{np.mean([a[s] for s in seeds]):.1f}", f"{np.mean([b[s] for s in seeds]):.1f}",
                     f"{comp.mean_difference:+.1f} [{comp.interval.low:+.1f}, {comp.interval.high:+.1f}]",
                     f"{comp.p_value:.3g}", str(comp.n)])
    if not rows:
        return []
    return [f"## {best['label']} against the predicted-state DQN (held out, paired by seed)", "",
            "Same seeds, records and delays; the DQN commands one of 11 force levels. With 5 seeds the exact "
            "sign-flip test's smallest p is 0.0625, so no single delay can be significant at 5 %: read the "
            "intervals.", "",
            *report.table_lines(["delay [s]", best["label"] + " %", "predicted-state DQN %",
                                 "difference, pp [95 % CI]", "p (sign flip)", "seeds"], rows)]


def marks_lines(curves_: dict) -> list[str]:
    rows = []
    for protocol in ("held_out", "in_sample"):
        for c in curves_.get(protocol, []):
            delays = sorted(d for d in c["points"] if c["points"][d])
            means = [_mean(c["points"], d) for d in delays]
            half, below = delay_curve.delay_marks(delays, means)
            rows.append([protocol.replace("_", "-"), c["label"], f"{_mean(c['points'], 0.0):.1f}",
                         "—" if half is None else f"{half:g}", "—" if below is None else f"{below:g}"])
    return report.table_lines(["protocol", "learner", "improvement at 0 s %", "largest delay keeping ≥ half of it [s]",
                               "smallest delay below 0 [s]"], rows)


def csv_text(curves_: dict, bounds: dict) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["protocol", "learner", "job", "delay_s", "mean", "low", "high", "n"])
    for protocol, values in bounds.items():
        for name, by_delay in values.items():
            for d, v in by_delay.items():
                w.writerow([protocol, name, "reference", d, f"{v:.4g}", "", "", 1])
    for protocol, cs in curves_.items():
        for c in cs:
            for d, by_seed in c["points"].items():
                if by_seed:
                    iv = _interval(list(by_seed.values()))
                    w.writerow([protocol, c["label"], c["job"], d, f"{iv.mean:.4g}", f"{iv.low:.4g}",
                                f"{iv.high:.4g}", len(by_seed)])
    return buf.getvalue()


def figure(path: Path, curves_: dict, bounds: dict) -> None:
    """Improvement against delay (symlog axis), one panel per protocol."""
    plt = report._plt()
    panels = [(p, t) for p, t in (("in_sample", "in-sample (Lucerne 260)"), ("held_out", "held-out records"))
              if p in curves_]
    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 4.6), squeeze=False)
    styles = {"clairvoyant": dict(color="k", lw=2), "lqr_tuned": dict(color="k", lw=2, ls="-."),
              "lqr_tuned_continuous": dict(color="k", lw=1.2, ls=":")}
    for ax, (protocol, title) in zip(axes[0], panels):
        for i, c in enumerate(curves_[protocol]):
            delays = sorted(d for d in c["points"] if c["points"][d])
            m, lo, hi = np.array([(iv.mean, iv.low, iv.high) for iv in
                                  (_interval(list(c["points"][d].values())) for d in delays)]).T
            # The DQN references in grey, told apart by their line style.
            style = (dict(color="0.55", ls="--" if "predicted" in c["label"] else ":")
                     if c["kind"] == "dqn" else dict(color=f"C{i}"))
            ax.plot(delays, m, marker="o", ms=3, label=c["label"], **style)
            if c["kind"] != "dqn":
                ax.fill_between(delays, lo, hi, color=style["color"], alpha=0.15)
        for name, values in bounds.get(protocol, {}).items():
            ds = sorted(values)
            ax.plot(ds, [values[d] for d in ds], label=REFERENCES[name].split(" (")[0], **styles[name])
        delay_curve.delay_axes(ax, "peak displacement improvement [%]")
        ax.set_title(title)
        ax.legend(fontsize=6, loc="lower left")  # each panel its own: the abstaining jobs are held out only
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def load(folder: Path) -> dict[str, dict]:
    return {job: report.load_run(folder / job) for job in JOBS if (folder / job / "results.json").exists()}


def dqn_folder(folder: Path) -> Path:
    """The DQN delay curve beside ``folder`` (``.../delay_curve``), else the archived one."""
    beside = folder.parent / "delay_curve"
    return beside if beside.is_dir() else delay_curve.ARCHIVE / "delay_curve"


def write_report(folder: Path, dqn_dir: Path | None = None, command: str | None = None) -> Path:
    """``folder/continuous_curve.md`` (+ ``.csv``, ``.png``) from every finished job."""
    jobs = load(folder)
    dqn_dir = dqn_folder(folder) if dqn_dir is None else dqn_dir
    dqn = delay_curve.load(dqn_dir) if dqn_dir.is_dir() else {}
    curves_ = curves(jobs, dqn)
    bounds = references_by_protocol(jobs)
    write_text_atomic(folder / f"{STUDY}.csv", csv_text(curves_, bounds))
    if curves_:
        figure(folder / f"{STUDY}.png", curves_, bounds)
    minutes = {job: r["timings"]["total_s"] / 60 for job, r in jobs.items()}
    settings = next(iter(jobs.values()), {})
    md = ["# The continuous delay curve", "",
          "Peak-displacement improvement, 100 (1 − controlled / uncontrolled) %, of TD3's and SAC's final policies "
          "(a continuous force in [−10, 10] kN on `paper_matched`) at the delay curve's eleven delays, beside the "
          "one-step and predicted-state DQN (11 force levels), the clairvoyant bound (which no causal controller "
          "can beat) and the tuned LQR, a strong causal baseline (the LQR with the exact predictor, its force price "
          "tuned per delay on the training record), with 11 levels and with a continuous, clipped force. Held-out numbers are the mean over the held-out records of "
          "each seed, then over seeds. The abstaining learners are scored by their validated margins (`calibrated`).", "",
          f"Settings: {settings.get('n_seeds', '?')} seeds, {settings.get('episodes', '?')} episodes of 6000 steps per "
          "run for the continuous learners (2 × 64 networks, batch 64, an update every 4 steps); the DQN jobs are "
          f"the delay curve's (`{shown(dqn_dir)}`), 400 episodes.", "",
          *([f"Regenerate: `{command}` (finished jobs are read, not rerun).", ""] if command else []),
          f"![continuous delay curve]({STUDY}.png)", "",
          "## The goals (held out)", "", *goal_lines(curves_, bounds)]
    for protocol, title in (("held_out", "Held out"), ("in_sample", "In-sample (trained and scored on Lucerne 260)")):
        if protocol in curves_:
            md += [f"## {title}: mean improvement % by delay", "", *curve_table(curves_[protocol], bounds.get(protocol, {}))]
    md += [*paired_lines(curves_), "## Where each learner stops helping", "", *marks_lines(curves_),
           "## Jobs", "",
           *report.table_lines(["job", "learner", "runs", "episodes", "wall time [min]", "env-steps/s"],
                               [[job, label_of(r, job), str(len(r["runs"])), str(r["episodes"]), f"{minutes[job]:.1f}",
                                 f"{r['timings']['env_steps_per_s']:,.0f}"] for job, r in jobs.items()]),
           f"Every number per delay: [`{STUDY}.csv`]({STUDY}.csv). Total job time {sum(minutes.values()):.1f} min.", ""]
    path = folder / f"{STUDY}.md"
    write_text_atomic(path, "\n".join(md))
    return path


def command(folder: Path) -> str:
    """The line that regenerates ``folder``'s jobs and report."""
    return regenerate_command(STUDY, {STUDY: folder}, shown(folder))


class Report(ReportCallback):
    """Renders ``continuous_curve.md`` when the multirun of ``sweeps/continuous_curve.yaml`` ends."""

    def render(self, folder: Path) -> Path:
        return write_report(folder, command=command(folder))


def main(argv=None):
    ap = delay_curve.folders_parser(__doc__.splitlines()[0], STUDY)
    ap.add_argument("--dqn", type=Path, default=None,
                    help="the DQN delay curve's folder (default: delay_curve beside FOLDER, else docs/results/delay_curve)")
    args = parse_folders(ap, argv, STUDY)
    for folder in args.folders:
        print(f"report: {write_report(folder, args.dqn, command(folder))}")


if __name__ == "__main__":
    main()
