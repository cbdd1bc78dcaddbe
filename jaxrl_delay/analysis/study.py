"""A study: several experiments (programs of different shapes) and one report over all of them.

Its parts are the jobs of three multiruns: ``sweeps/study.yaml`` (its jobs: the files of
``sweeps/study_part/``, written to ``multirun/study/<part>/``), and the delay curve's and the safe
learner's (``sweeps/delay_curve.yaml``, ``sweeps/safe_learner.yaml``; parts ``delay_curve_<job>``
and ``safe_<job>``, read from ``FOLDER/<part>/``, else from ``delay_curve/<job>/`` and
``safe_learner/<job>/`` beside ``FOLDER``). ``python -m jaxrl_delay.analysis.study [FOLDER ...]``
(default: ``multirun/study`` and the archived ``docs/results/study``) runs nothing: it writes
``FOLDER/study.md`` from the finished parts, as the study config's Hydra callback (:class:`Report`)
does when its multirun ends. The report: every controller on the paper's record, the held-out
records, paired comparisons against one-step DQN, best of training against the chance level, each
ablation against the default run of the same seeds, which method wins, the delay curve, the safe
learner, the classic-control part (``FOLDER/classic_control/``) and each part's own table.

Paired tests: the exact sign-flip permutation test (and Wilcoxon beside it), with Holm's
correction within each family (one record's comparisons; one ablation's rows).
"""

from __future__ import annotations

import os
from pathlib import Path

from ..files import write_text_atomic
from . import classic_control, cli, curves, delay_curve, safe_learner
from . import frame as F
from . import paired as P
from . import structural_run as S
from .parts import expanded_overrides, resolved_parts  # noqa: F401  (expanded_overrides: the tests')
from .labels import AGENTS, label
from .tables import difference, holm_by, table_lines

CLASSIC_CONTROL = "classic_control"  # the part read by analysis/classic_control.py (gymnax grids)
FIGURES = ("fig_responses.png", "fig_training_reward.png", "fig_filters.png")
SOURCES = {"study": "", "delay_curve": "delay_curve_", "safe_learner": "safe_"}  # each multirun's part prefix


def parts() -> dict[str, dict]:
    """Every part: ``{name: {sweep, job}}``, the jobs of each multirun in its sweep's order."""
    return {f"{prefix}{job}": {"sweep": sweep, "job": job} for sweep, prefix in SOURCES.items()
            for job in cli.jobs(sweep)}


PARTS = parts()



def _rows(table, name):
    """A part's displacement rows of its results table (:func:`structural_run.results_rows`)."""
    rows = F.select(table, job=name)
    return S.results_rows(rows, "", rows.learner[rows.learner != ""].iloc[0], ("displacement",))


def _name(rows, method: str) -> str:
    learned = rows[rows.learner != ""]
    return label(method, learned.learner.iloc[0], learned.observe.iloc[0], agent=learned.agent.iloc[0])


def _cells(r: dict, paper: bool = True) -> list[str]:
    return [r["improvement"].format(), *(r[c].format() if c in r else "" for c in ("best", "chance")),
            S.lqr_to_clairvoyant_cell(r), f"{r['paper'][2]:g}" if paper and "paper" in r else ""]


def _aware(table, loaded) -> list[str]:
    """The study's parts whose learner observes more than the delayed state (the delay-aware DQNs)."""
    def aware(rows):
        return (rows.observe != "paper").any() or rows.agent.isin(list(AGENTS)).any()

    return [n for n in loaded if PARTS.get(n, {}).get("sweep") == "study" and aware(F.select(table, job=n))]


def _baseline_table(table, loaded) -> list[str]:
    """Every controller on the paper's record and structure, in-sample, in one table."""
    rows = [(r["delay_s"], [f"{r['delay_s']:g}", _name(F.select(table, job=n), r["method"]), f"{r['uncontrolled']:.2f}",
                            *_cells(r, n == "methods")])
            for n in ["methods", *_aware(table, loaded)] if n in loaded for r in _rows(table, n)
            if r["protocol"] == "in_sample" and (n == "methods" or not S.is_model_based(r["method"]))]
    return table_lines(["delay [s]", "controller", "uncontrolled peak [cm]", "final improvement %",
                        "best of training %", "chance level %", S.LQR_TO_CLAIRVOYANT, "paper %"],
                       [r for _, r in sorted(rows, key=lambda t: t[0])])


def _held_out_table(table, loaded) -> list[str]:
    """Final improvement on each record never used in training or selection (one column each)."""
    cells, records = {}, []
    for n in [p for p in ("methods", "synthetic_training") if p in loaded] + _aware(table, loaded):
        for r in _rows(table, n):
            model = S.is_model_based(r["method"])
            if r["protocol"] != "held_out" or (model and n != "methods"):
                continue
            records += [] if r["record"] in records else [r["record"]]
            key = ("— (model-based)" if model else loaded[n]["motion"], r["delay_s"],
                   _name(F.select(table, job=n), r["method"]))
            cells.setdefault(key, {})[r["record"]] = r["improvement"].format()
    return table_lines(["trained on", "delay [s]", "controller", *records],
                       [[t, f"{d:g}", m, *(by.get(rec, "") for rec in records)]
                        for (t, d, m), by in sorted(cells.items(), key=lambda kv: kv[0][1])])


def _paired_table(rows: list[dict]) -> list[str]:
    """Paired comparisons as a table; Holm's correction within each record (one family per record)."""
    if not rows:
        return ["None finished yet.", ""]
    cells = [[p["record"], f"{p['delay_s']:g}", f"{p['method']} − {p['baseline']}", difference(p),
              f"{p['p_sign_flip']:.3g}", f"{p['p_wilcoxon']:.3g}", "yes" if p["significant"] else "no",
              "yes" if rej else "no"] for p, rej in zip(rows, holm_by(rows, lambda p: p["record"]))]
    return table_lines(["record", "delay [s]", "difference", "pp, mean [95 % CI]", "p (sign-flip)", "p (Wilcoxon)",
                        "significant at 0.05", "significant after Holm (family: the record's rows)"], cells)


def _ablation_table(table, loaded, spec) -> list[str]:
    """Each ablation against the default, paired by seed, with Holm's correction over the family."""
    rows = [(n, p) for n in loaded if n.startswith("ablation") and "methods" in loaded
            for p in P.paired_across(F.select(table, job=n), F.select(table, job="methods"), n, "methods")
            if p["protocol"] == "in_sample"]
    if not rows:
        return ["No ablation has finished yet.", ""]
    reject = holm_by([p | {"ablation": n} for n, p in rows], lambda p: p["ablation"])
    cells = [[n.removeprefix("ablation_"), spec[n]["about"], f"{p['delay_s']:g}", p["method"].split(" (")[0],
              f"{p['mean_a']:.1f}", f"{p['mean_b']:.1f}", difference(p), f"{p['p_sign_flip']:.3g}",
              f"{p['p_wilcoxon']:.3g}", "yes" if rej else "no"] for (n, p), rej in zip(rows, reject)]
    return table_lines(["ablation", "change", "delay [s]", "method", "ablated final %", "default final %",
                        "ablated − default, pp", "p (sign-flip)", "p (Wilcoxon)",
                        "significant after Holm (family: the ablation's rows)"], cells)


def _winner_table(table, loaded) -> list[str]:
    """Filtered minus one-step DQN, paired by seed, under the default and under every ablation (a
    filter-only ablation's filtered runs against the default one-step runs of the same seeds)."""
    if "methods" not in loaded:
        return ["The `methods` part has not finished yet.", ""]
    out = []
    for n in ["methods", *(n for n in loaded if n.startswith("ablation"))]:
        rows = F.select(table, job=n)
        one = rows if "one_step" in F.methods(rows) else F.select(table, job="methods")
        for record, protocol in P.records(rows):
            for d in sorted(F.delays(rows[rows.learner != ""])) if protocol == "in_sample" else ():
                cells = ["default" if n == "methods" else n.removeprefix("ablation_"), f"{d:g}"]
                for policy in ("final", "best"):
                    p = P.paired_row(record, protocol, d, "filtered", "one_step", "",
                                     P.seed_reductions(rows, record, "filtered", d, policy=policy),
                                     P.seed_reductions(one, record, "one_step", d, policy=policy))
                    cells += [f"{p['mean_a']:.1f}", f"{p['mean_b']:.1f}", difference(p),
                              f"{p['p_sign_flip']:.3g}"] if p else [""] * 4
                out.append(cells)
    return table_lines(["setting", "delay [s]", "filtered final %", "one-step final %",
                        "final: filtered − one-step, pp", "p", "filtered best %", "one-step best %",
                        "best of training: filtered − one-step, pp", "p"], out)


def _part_section(name: str, part: dict, table, results: dict, out: Path) -> list[str]:
    folder = part["folder"]
    link = Path(os.path.relpath(folder, out)).as_posix()
    overrides = f"Overrides: `{' '.join(part['overrides'])}`. " if part["overrides"] is not None else ""
    rows = F.select(table, job=name)
    md = [f"### {name}", "", f"_{part['about']}_", "",
          f"{overrides}Wall time {results['timings']['total_s'] / 60:.1f} min "
          f"({results['n_seeds']} seeds, {results['episodes']} episodes).", "",
          *table_lines(["record", "protocol", "delay [s]", "method", "final %", "best of training %", "chance level %",
                        S.LQR_TO_CLAIRVOYANT, "paper %"],
                       [[r["record"], r["protocol"], f"{r['delay_s']:g}", _name(rows, r["method"]), *_cells(r)]
                        for r in _rows(table, name)])]
    paired = P.paired_rows(rows)
    if paired:
        md += ["Paired by seed against one-step DQN (final policy, peak displacement improvement):", "",
               *_paired_table(paired)]
    return [*md, f"Full table (velocity and acceleration too): [`{link}/results.md`]({link}/results.md)", "",
            *(f"![{name}: {fig}]({link}/{fig})" for fig in FIGURES if (folder / fig).exists()), ""]


def _curve_section(table, spec, out: Path) -> list[str]:
    """The delay curve's figure and its where-each-learner-stops table, from its finished parts."""
    jobs = {p["job"]: p["folder"] for n, p in spec.items() if p["sweep"] == "delay_curve" and n in set(table.job)}
    if not jobs:
        return []
    curve = F.load(jobs)
    found, refs = delay_curve.learners(curve), delay_curve.bounds(curve)
    curves.figure(out / "delay_curve.png", delay_curve.panels(found, refs))
    return ["## The delay curve", "", "Final policies (and in-sample best of training) from 0 to 10 s, beside "
            "the clairvoyant bound and the tuned LQR (parts `delay_curve_*`).", "", "![delay curve](delay_curve.png)",
            "", *curves.marks_lines(delay_curve.marks(found))]


def _safe_section(table) -> list[str]:
    """The safe learner's goals and levers (the state lever's base: the delay curve's held-out part)."""
    held = F.select(table, job="safe_held_out")
    if held.empty:
        return []
    curve = F.select(table, job="delay_curve_held_out")
    md = ["## The safe learner (`agent=safe`)", "",
          "Final policies held out, abstaining with a margin validated on synthetic motions (parts `safe_*`; "
          "details in `safe_learner.md` of `python -m jaxrl_delay.analysis.safe_learner`).", "",
          *safe_learner.goal_summary(held), *safe_learner.goal_table(held),
          "Levers, paired by seed, Holm's correction within each lever:", "",
          *safe_learner.lever_table(safe_learner.lever_rows(held, curve if len(curve) else None))]
    in_sample = F.select(table, job="safe_in_sample_0s")
    return md + (["In-sample at 0 s:", "", *safe_learner.in_sample_lines(in_sample)] if len(in_sample) else [])


def _classic_control_section(out: Path) -> list[str]:
    """The classic-control part (``out/classic_control``, else beside ``out``), its headings one level down."""
    folder = out / CLASSIC_CONTROL if (out / CLASSIC_CONTROL).exists() else out.parent / CLASSIC_CONTROL
    try:
        studies = classic_control.load(folder)
    except FileNotFoundError:
        return []
    body = classic_control.markdown(studies).split("\n", 1)[1].replace("\n## ", "\n### ")
    return ["## Classic control under action delays (part `classic_control`)", body, ""]


def write_study(out: Path, spec: dict | None = None, command: str | None = None) -> Path:
    """``out/study.md`` from every part of ``spec`` (default: :data:`PARTS`) that has finished (a part
    not yet run is listed as such)."""
    out = Path(out)
    spec = resolved_parts(out, PARTS if spec is None else spec)
    folders = {n: p["folder"] for n, p in spec.items()}
    table, loaded = F.load(folders), F.summaries(folders)
    some = next(iter(loaded.values()), None)
    md = ["# jaxrl_delay study", "",
          f"Measured wall time of all parts: {sum(r['timings']['total_s'] for r in loaded.values()) / 60:.1f} min "
          "(each job's machine is in its versions.json)"
          + (f"; {some['n_seeds']} seeds, {some['episodes']} episodes per run." if some else "."), "",
          "All numbers are peak-displacement improvements, 100 (1 − controlled / uncontrolled) %, as mean and "
          "95 % bootstrap interval over seeds. 'Final' is the policy at the end of training; 'best of training' "
          "is the best greedy evaluation during training, selected on the training record; 'chance level' is "
          "that same selection over as many untrained networks. Paired tests: sign-flip permutation (exact) and "
          "Wilcoxon signed-rank on the per-seed differences.", "",
          *([f"Regenerate every part and this report: `{command}` (finished parts are read, not rerun).", ""]
            if command else []),
          "## Every controller, in-sample (paper_matched, trained and scored on Lucerne 260)", "",
          f"'{S.LQR_TO_CLAIRVOYANT}' places a learner's final and best-of numbers between the tuned LQR "
          "(0: the LQR with the exact predictor, its force price tuned on the training record, a strong causal "
          "baseline, not a bound) and the clairvoyant bound (1: the best plan for the record known in advance, "
          "which no causal controller can beat); above 0 is above the tuned LQR.", "",
          *_baseline_table(table, loaded), "## Held-out records", "", *_held_out_table(table, loaded),
          "## Paired comparisons", ""]
    methods = F.select(table, job="methods")
    if len(methods):
        md += ["Each learner against one-step DQN on the same seeds (the `methods` part):", "",
               *_paired_table(P.paired_rows(methods))]
        for n in _aware(table, loaded):
            md += [f"`{n}` ({_name(F.select(table, job=n), 'one_step')}) against one-step DQN, same seeds:", "",
                   *_paired_table(P.paired_across(F.select(table, job=n), methods, n, "methods", "one_step"))]
    md += ["## Best of training against the chance level", "",
           "Each seed's best-of-training number against the same selection over as many untrained networks "
           "(same seed): where the difference is not significant, luck explains the best-of number.", "",
           *_paired_table([p for n in ["methods", *_aware(table, loaded)] if n in loaded
                           for p in P.best_vs_chance_rows(F.select(table, job=n))]),
           "## Ablations (each against the default run of the same seeds, in-sample)", "",
           *_ablation_table(table, loaded, spec),
           "## Which method wins, under the default and under each ablation (in-sample, paired by seed)", "",
           *_winner_table(table, loaded), *_curve_section(table, spec, out), *_safe_section(table),
           *_classic_control_section(out), "## Parts", ""]
    for n, part in spec.items():
        md += (_part_section(n, part, table, loaded[n], out) if n in loaded else
               [f"### {n}", "", f"_{part['about']}_", "", "not run yet (no results.json)", ""])
    path = out / "study.md"
    write_text_atomic(path, "\n".join(md))
    return path


def command(out: Path) -> str:
    """The line that regenerates every part of the study in ``out`` (the delay curve's and the safe
    learner's beside it) and its report."""
    folders = {s: out if s == "study" else out.parent / s for s in SOURCES}
    return cli.regenerate_command("study", folders, cli.shown(out))


Report, main = cli.report(__name__, __doc__, "study", lambda out, args: write_study(out, PARTS, command(out)))


if __name__ == "__main__":
    main()
