"""The continuous delay curve: SAC and TD3 on the structure with a continuous force, at every delay.

Its jobs are one multirun, ``python -m jaxrl_delay -m --config-name continuous_curve`` (see
``sweeps/README.md``): the job ``+continuous_curve_part=<job>`` writes ``multirun/continuous_curve/<job>/``.
``python -m jaxrl_delay.analysis.continuous_curve [FOLDER ...] [--dqn DIR]`` (default:
``multirun/continuous_curve`` and the archived ``docs/results/continuous_curve``) runs nothing: it writes
``FOLDER/continuous_curve.md``, ``.csv`` and ``.png`` from the jobs' results only, beside the DQN delay
curve's jobs in ``--dqn`` (by default the ``delay_curve`` folder beside ``FOLDER``). A job that
abstains is scored by its abstaining policy; a residual job (its action corrects a base law) is named so.

The goals (held out, final policies, mean over the held-out records of each seed, then over seeds):
the best continuous learner within 2 pp of the continuous tuned LQR at 0 s and at or above the
11-level tuned LQR at 0-0.1 s; its abstaining version doing no harm at any delay
(a mean of at least -2 % and the lower end of the 95 % interval at least -5 %).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..files import write_text_atomic
from . import cli, curves
from . import frame as F
from .labels import REFERENCES, label
from .paired import compare
from .tables import csv_text, difference, jobs_table, table_lines

STUDY = "continuous_curve"
SHORT_DELAYS = (0.0, 0.01, 0.02, 0.05, 0.1)  # where the best learner should reach the 11-level tuned LQR
NEAR_CONTINUOUS_LQR = 2.0  # pp below the continuous tuned LQR at 0 s
NO_HARM_MEAN, NO_HARM_LOW = -2.0, -5.0
_mean = curves.mean


def curve(job: str, rows, base: str | None, method: str | None = None, suffix: str = "") -> dict:
    """A job's curve: ``{label, job, dqn, abstaining, residual, points: {delay: {seed: value}}}``."""
    abstaining = bool((rows.policy == "abstaining").any()) and method is None
    method = method or F.methods(rows)[0]
    scope = "held_out" if curves.held_out(rows) else "training"
    policy = "abstaining" if abstaining else "final"
    learner = rows.learner[rows.learner != ""].iloc[0]
    name = label(method if suffix else learner, learner, rows.observe.iloc[0], abstaining, base)
    return dict(label=name + suffix, job=job, dqn=bool(suffix), abstaining=abstaining, residual=bool(base),
                points={d: curves.seeds(rows, method, d, policy, scope) for d in F.delays(rows)})


def collect(table, runs: dict, dqn) -> tuple[dict, dict]:
    """``({protocol: [curves]}, {protocol: {reference: {delay: value}}})``: every continuous job, then the
    DQN delay curve's one-step and predicted-state jobs of the same protocol."""
    found: dict[str, list] = {}
    refs: dict[str, dict] = {}
    for job, summary in runs.items():
        rows = F.select(table, job=job)
        protocol = "held_out" if curves.held_out(rows) else "in_sample"
        found.setdefault(protocol, []).append(curve(job, rows, summary.get("residual_base")))
        values = curves.references(rows, "held_out" if protocol == "held_out" else "training")
        if values and protocol not in refs:
            refs[protocol] = values
    for protocol in found:
        for job in (protocol, f"{protocol}_predicted"):
            rows = F.select(dqn, job=job)
            if len(rows):
                found[protocol].append(curve(job, rows, None, "one_step", " (11 levels)"))
    return found, refs


def best_learner(held: list[dict], from_scratch: bool = False) -> dict | None:
    """The greedy continuous learner with the highest held-out mean over the short delays (0-0.1 s);
    ``from_scratch``: among those that learn the whole force (not a residual on a base law)."""
    candidates = [c for c in held if not c["dqn"] and not c["abstaining"] and not (from_scratch and c["residual"])]
    if not candidates:
        return None
    return max(candidates, key=lambda c: np.nanmean([_mean(c["points"], d) for d in SHORT_DELAYS]))


def short_delay_cells(c: dict, tuned: dict[float, float]) -> str:
    """``0 s: 96.5 vs 93.3 (yes); ...``: a learner's held-out mean against the 11-level tuned LQR at
    each short delay, with its 95 % interval where it does not reach it."""
    cells = []
    for d in SHORT_DELAYS:
        if d not in tuned or not c["points"].get(d):
            continue
        iv = curves.interval(c["points"][d].values())
        verdict = "yes" if iv.mean >= tuned[d] else f"**no**, [{iv.low:.1f}, {iv.high:.1f}]"
        cells.append(f"{d:g} s: {iv.mean:.1f} vs {tuned[d]:.1f} ({verdict})")
    return "; ".join(cells)


def goal_lines(found: dict, refs: dict) -> list[str]:
    """The goals, each with its numbers and a verdict."""
    held, b = found.get("held_out", []), refs.get("held_out", {})
    best = best_learner(held)
    if best is None or "lqr_tuned" not in b or "lqr_tuned_continuous" not in b:
        return ["The held-out jobs or their tuned-LQR rows are not finished yet.", ""]
    zero = curves.interval(best["points"][0.0].values())
    gap = zero.mean - b["lqr_tuned_continuous"][0.0]
    lines = [f"The best continuous learner held out (the highest mean over 0–0.1 s) is **{best['label']}**"
             + (" (its zero action is the continuous tuned LQR)." if best["residual"] else "."), "",
             f"- **Within {NEAR_CONTINUOUS_LQR:g} pp of the continuous tuned LQR at 0 s:** "
             f"{'yes' if gap >= -NEAR_CONTINUOUS_LQR else '**no**'}: {zero.mean:.1f} % [{zero.low:.1f}, "
             f"{zero.high:.1f}] against {b['lqr_tuned_continuous'][0.0]:.1f} % ({gap:+.1f} pp).",
             "- **At or above the 11-level tuned LQR at 0–0.1 s:** " + short_delay_cells(best, b["lqr_tuned"]) + "."]
    scratch = best_learner(held, from_scratch=True)
    if scratch is not best:
        lines.append(f"- **The best learner from scratch** (it learns the whole force) is {scratch['label']}: "
                     + short_delay_cells(scratch, b["lqr_tuned"]) + ".")
    mine = f"abstaining {best['label']}"  # the goal is the best learner's abstaining version
    abstaining = sorted((c for c in held if c["abstaining"]), key=lambda c: c["label"] != mine)
    if not any(c["label"] == mine for c in abstaining):
        lines.append(f"- **{mine}:** not run (no abstaining job of the best learner).")
    for c in abstaining:
        ivs = {d: curves.interval(by_seed.values()) for d, by_seed in sorted(c["points"].items())}
        fails = [f"{d:g} s ({iv.format()})" for d, iv in ivs.items() if not (iv.mean >= NO_HARM_MEAN and
                                                                            iv.low >= NO_HARM_LOW)]
        role = " (the best learner's)" if c["label"] == mine else ""
        verdict = (f"yes, at all {len(ivs)} delays." if not fails else
                   f"**no** at {len(fails)} of {len(ivs)}: " + ", ".join(fails) + ".")
        lines.append(f"- **{c['label']}{role} does no harm at every delay** (mean ≥ {NO_HARM_MEAN:g} %, lower 95 % "
                     f"bound ≥ {NO_HARM_LOW:g} %): " + verdict)
    return lines + [""]


def curve_table(cs: list[dict], refs: dict) -> list[str]:
    """Mean improvement per learner (rows) and delay (columns), the references first."""
    delays = sorted({d for c in cs for d in c["points"]})
    rows = [[REFERENCES[name], *(f"{values[d]:.1f}" if d in values else "" for d in delays)]
            for name, values in refs.items()]
    rows += [[c["label"] + (" (calibrated)" if c["abstaining"] else ""),
              *(f"{_mean(c['points'], d):.1f}" if c["points"].get(d) else "" for d in delays)] for c in cs]
    return table_lines(["learner", *(f"{d:g} s" for d in delays)], rows)


def paired_lines(found: dict) -> list[str]:
    """The best continuous learner against the predicted-state DQN, paired by seed, held out."""
    held = found.get("held_out", [])
    best = best_learner(held)
    dqn = next((c for c in held if c["dqn"] and c["label"].startswith("predicted")), None)
    if best is None or dqn is None:
        return []
    rows = [[f"{d:g}", f"{p['mean_a']:.1f}", f"{p['mean_b']:.1f}", difference(p), f"{p['p_sign_flip']:.3g}",
             str(p["n"])] for d in sorted(best["points"])
            if (p := compare(best["points"][d], dqn["points"].get(d, {}), min_seeds=2))]
    if not rows:
        return []
    return [f"## {best['label']} against the predicted-state DQN (held out, paired by seed)", "",
            "Same seeds, records and delays; the DQN commands one of 11 force levels. With 5 seeds the exact "
            "sign-flip test's smallest p is 0.0625, so no single delay can be significant at 5 %: read the "
            "intervals.", "",
            *table_lines(["delay [s]", best["label"] + " %", "predicted-state DQN %", "difference, pp [95 % CI]",
                          "p (sign flip)", "seeds"], rows)]


def csv_rows(found: dict, refs: dict) -> list[list]:
    rows = [[protocol, name, "reference", d, f"{v:.4g}", "", "", 1]
            for protocol, values in refs.items() for name, by_delay in values.items() for d, v in by_delay.items()]
    for protocol, cs in found.items():
        for c in cs:
            for d, by_seed in c["points"].items():
                if by_seed:
                    iv = curves.interval(by_seed.values())
                    rows.append([protocol, c["label"], c["job"], d, *(f"{v:.4g}" for v in (iv.mean, iv.low, iv.high)),
                                 len(by_seed)])
    return rows


def panels(found: dict, refs: dict) -> dict[str, dict]:
    out = {}
    for protocol, title in (("in_sample", "in-sample (Lucerne 260)"), ("held_out", "held-out records")):
        if protocol in found:  # the DQN curves in grey, told apart by their line style
            lines = [(c["label"], c["points"], dict(color="0.55", ls="--" if "predicted" in c["label"] else ":")
                      if c["dqn"] else dict(color=f"C{i}"), not c["dqn"]) for i, c in enumerate(found[protocol])]
            out[title] = {"lines": lines, "references": refs.get(protocol, {})}
    return out


def write_report(folder: Path, dqn_dir: Path | None = None, command: str | None = None) -> Path:
    """``folder/continuous_curve.md`` (+ ``.csv``, ``.png``) from every finished job."""
    folders = {job: folder / job for job in cli.jobs(STUDY)}
    table, runs = F.load(folders), F.summaries(folders)
    dqn_dir = dqn_folder(folder) if dqn_dir is None else dqn_dir
    dqn = F.load({job: dqn_dir / job for job in cli.jobs("delay_curve")})
    found, refs = collect(table, runs, dqn)
    write_text_atomic(folder / f"{STUDY}.csv", csv_text(["protocol", "learner", "job", "delay_s", "mean", "low",
                                                         "high", "n"], csv_rows(found, refs)))
    if found:
        curves.figure(folder / f"{STUDY}.png", panels(found, refs))
    settings = next(iter(runs.values()), {})
    md = ["# The continuous delay curve", "",
          "Peak-displacement improvement, 100 (1 − controlled / uncontrolled) %, of TD3's and SAC's final policies "
          "(a continuous force in [−10, 10] kN on `paper_matched`) at the delay curve's eleven delays, beside the "
          "one-step and predicted-state DQN (11 force levels), the clairvoyant bound (which no causal controller "
          "can beat) and the tuned LQR, a strong causal baseline (the LQR with the exact predictor, its force price "
          "tuned per delay on the training record), with 11 levels and with a continuous, clipped force. Held-out "
          "numbers are the mean over the held-out records of each seed, then over seeds. The abstaining learners "
          "are scored by their validated margins.", "",
          f"Settings: {settings.get('n_seeds', '?')} seeds, {settings.get('episodes', '?')} episodes of 6000 steps per "
          "run for the continuous learners (2 × 64 networks, batch 64, an update every 4 steps); the DQN jobs are "
          f"the delay curve's (`{cli.shown(dqn_dir)}`), 400 episodes.", "",
          *cli.regenerate_lines(command),
          f"![continuous delay curve]({STUDY}.png)", "", "## The goals (held out)", "", *goal_lines(found, refs)]
    for protocol, title in (("held_out", "Held out"), ("in_sample", "In-sample (trained and scored on Lucerne 260)")):
        if protocol in found:
            md += [f"## {title}: mean improvement % by delay", "",
                   *curve_table(found[protocol], refs.get(protocol, {}))]
    labels = {c["job"]: c["label"] for cs in found.values() for c in cs if not c["dqn"]}
    md += [*paired_lines(found), "## Where each learner stops helping", "",
           *curves.marks_lines([(p, c["label"], c["points"]) for p in ("held_out", "in_sample")
                                for c in found.get(p, [])]),
           "## Jobs", "", *jobs_table(runs, labels),
           f"Every number per delay: [`{STUDY}.csv`]({STUDY}.csv). Total job time "
           f"{sum(r['timings']['total_s'] / 60 for r in runs.values()):.1f} min.", ""]
    path = folder / f"{STUDY}.md"
    write_text_atomic(path, "\n".join(md))
    return path


def dqn_folder(folder: Path) -> Path:
    """The DQN delay curve beside ``folder`` (``.../delay_curve``), else the archived one."""
    beside = folder.parent / "delay_curve"
    return beside if beside.is_dir() else cli.ARCHIVE / "delay_curve"


def render(folder: Path, args) -> Path:
    """``folder``'s report, with the line that regenerates its jobs and report."""
    return write_report(folder, args.dqn, cli.regenerate_command(STUDY, {STUDY: folder}, cli.shown(folder)))


Report, main = cli.report(__name__, __doc__, STUDY, render, [("--dqn", dict(
    type=Path, default=None, help="the DQN delay curve's folder (default: delay_curve beside FOLDER, "
                                  "else docs/results/delay_curve)"))])


if __name__ == "__main__":
    main()
