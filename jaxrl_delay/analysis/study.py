"""A study: several experiments (programs of different shapes) and one report over all of them.

Each part is one job of one multirun, ``python -m jaxrl_delay -m --config-name study``
(see ``sweeps/README.md``): the job ``+study_part=<part>`` (its config: ``sweeps/study_part/<part>.yaml``)
writes ``multirun/study/<part>/``. The delay curve's parts are the jobs of ``sweeps/delay_curve.yaml`` and
the safe learner's those of ``sweeps/safe_learner.yaml``, the same way.

``python -m jaxrl_delay.analysis.study [FOLDER ...]`` (default: ``multirun/study`` and the archived
``docs/results/study``, where they exist) runs nothing: it writes ``FOLDER/study.md`` from the parts' finished
runs, each read from ``FOLDER/<part>/`` (the delay curve's and the safe learner's parts, where that
folder does not exist, from ``delay_curve/<job>/`` and ``safe_learner/<job>/`` beside ``FOLDER``). The
study config's Hydra callback (:class:`Report`) does the same when its multirun ends. The report:

* every controller on the paper's record in one table (uncontrolled peak, LQR with and without a
  predictor, one-step, n-step, delay-shifted, filtered and delay-aware DQN), with final, best of
  training and chance level;
* the held-out records (trained on Lucerne 260 or on synthetic motions: ``conf/held_out/``);
* paired comparisons against one-step DQN, and best of training against the chance level;
* each ablation against the default run of the same seeds;
* each part's own table and figures, with its measured wall time and its overrides;
* the classic-control part (``FOLDER/classic_control/``): delayed CartPole-v1 and Acrobot-v1, gymnax
  grids read by :mod:`jaxrl_delay.analysis.classic_control`.

Paired tests use the exact sign-flip permutation test (and Wilcoxon beside it), with Holm's
correction within each family (one record's comparisons; one ablation's rows).

Parts that share shapes could share one program; they are separate here because their tables are
separate (ablations) or their shapes differ (the delay-aware learner observes 1000 more inputs).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from . import classic_control, delay_curve, report, safe_learner
from .delay_curve import SWEEPS, ReportCallback, folders_parser, parse_folders, regenerate_command, shown

CLASSIC_CONTROL = "classic_control"  # the part read by analysis/classic_control.py (gymnax grids)

# Each part: what it is (``about``), the job that runs it (job ``job`` of ``sweeps/<sweep>.yaml``, whose
# config is ``sweeps/<sweep>_part/<job>.yaml``: its overrides), and how the report uses it. Ablations
# that change both learners run both; those that only touch the filtered target run the filtered
# learner alone: its one-step partner would repeat the `methods` part's run (random streams depend on
# the seed alone, train.run_key), so the report pairs it with that run instead.
PARTS: dict[str, dict] = {
    "methods": {
        "about": "paper_matched, Lucerne 260 (in-sample, the paper's protocol) and three held-out records: "
                 "every learner that shares one program"},
    "paper_structure": {
        "about": "the structure exactly as the paper states it (T = 0.1 s, damping ratio 0.994), delay 0"},
    "synthetic_training": {
        "about": "held-out protocol: trained on a fresh synthetic motion every episode, scored on real records"},
    "delay_aware": {
        "about": "one-step DQN that observes the forces in flight (a separate program: 500 more inputs at 5 s). "
                 "At delay 0 nothing is in flight; at 10 s it would observe 1000 more inputs and train about 16x "
                 "slower than the plain learner on this CPU, so the study runs it at 5 s (delay_predicted covers "
                 "10 s with 2 inputs)",
        "method_label": "delay-aware DQN (one-step, observes the forces in flight)",
        "against": {"part": "methods", "method": "one_step"}},
    "delay_predicted": {
        "about": "one-step DQN that observes the Smith predictor's state instead: the displacement and velocity "
                 "the forces in flight will have produced when its own command first acts (2 more inputs)",
        "method_label": "delay-aware DQN, predicted state (one-step, observes u, v predicted through the delay)",
        "against": {"part": "methods", "method": "one_step"}},
    "ablation_sync20": {"about": "the paper's slow target sync: 20 syncs over the run, as the paper's every 50 of "
                                 "1000 episodes (its number of syncs, not its period), instead of every episode"},
    "ablation_penalty_per_N": {"about": "the paper's literal force penalty, 0.005 per N"},
    "ablation_no_penalty": {"about": "no force penalty"},
    "ablation_unscaled": {"about": "target weights not divided by their sum (the paper's literal target)"},
    "ablation_p05": {"about": "filter threshold p = 5 %"},
    "ablation_p30": {"about": "filter threshold p = 30 %"},
    "ablation_geometric_bootstrap": {"about": "gamma_(n+1) = 0.99^(n+1) instead of the filter value after the cut"},
}
for _name, _part in PARTS.items():
    _part.update(sweep="study", job=_name)
    if _name.startswith("ablation"):
        _part["against"] = {"part": "methods"}
# The delay curve (analysis/delay_curve.py): its four jobs, 11 delays from 0 to 10 s.
PARTS.update({f"delay_curve_{job}": {"about": f"the delay curve, {job.replace('_', ' ')}: 11 delays from 0 to 10 s",
                                     "curve": job, "sweep": "delay_curve", "job": job} for job in delay_curve.JOBS})
# The safe learner (analysis/safe_learner.py): agent=safe held out along the curve, and in-sample at 0 s.
PARTS.update({f"safe_{job}": {"about": f"the safe learner (agent=safe), {job.replace('_', ' ')}", "safe": job,
                              "sweep": "safe_learner", "job": job} for job in safe_learner.JOBS})
del _name, _part


def part_folder(out: Path, name: str, part: dict) -> Path:
    """Where a part's run is: ``out/<part>``, or for the delay curve's and the safe learner's parts
    (where that does not exist) their own study's folder beside ``out``."""
    own = out / name
    if own.exists():
        return own
    if "curve" in part:
        return out.parent / "delay_curve" / part["curve"]
    if "safe" in part:
        return out.parent / "safe_learner" / part["safe"]
    return own


def _shown_override(item: str, folder: Path) -> str:
    """An override as the report shows it: a held-out record list (``+held_out=X``) as the records
    the run was scored on (its ``config_resolved.yaml``), as ``eval.records=[...]``."""
    resolved = folder / "config_resolved.yaml"
    if item.lstrip("+").startswith("held_out=") and resolved.exists():
        return "eval.records=[" + ",".join(OmegaConf.load(resolved).eval.records) + "]"
    return item


def part_file(group: str, job: str) -> Path:
    """The config of one job of a study's multirun: ``sweeps/<group>/<job>.yaml`` (``group``:
    ``<study>_part``)."""
    return SWEEPS / group / f"{job}.yaml"


def _value(v: Any) -> str:
    """A config value as an override spells it."""
    if isinstance(v, bool):
        return str(v).lower()
    if v is None:
        return "null"
    if isinstance(v, list):
        return "[" + ",".join(_value(x) for x in v) + "]"
    return str(v)


def _flat(node: dict, prefix: str = "") -> list[str]:
    out = []
    for k, v in node.items():
        out += _flat(v, f"{prefix}{k}.") if isinstance(v, dict) else [f"{prefix}{k}={_value(v)}"]
    return out


def file_overrides(path: Path) -> list[str]:
    """What a job's part file stands for, as overrides of the main config: its group choices
    (``override /experiment: X`` as ``experiment=X``), its keys, then the groups it adds
    (``/held_out: X`` as ``+held_out=X``). The job's ``name`` (its folder) is left out."""
    cfg = OmegaConf.to_container(OmegaConf.load(path))
    choices, added = [], []
    for entry in cfg.pop("defaults", []):
        if isinstance(entry, str):  # _self_, or a config of the file's own group
            added += [] if entry == "_self_" else [entry]
            continue
        ((key, option),) = entry.items()
        if key.startswith("override "):
            choices.append(f"{key.removeprefix('override ').strip().lstrip('/')}={option}")
        else:
            added.append(f"+{key.lstrip('/')}={option}")
    cfg.pop("name", None)
    return [*choices, *_flat(cfg), *added]


def _selected_part(item: str) -> Path | None:
    """The part file an override selects (``+<study>_part=<job>``), if it selects one that exists."""
    group, _, job = item.lstrip("+").partition("=")
    path = part_file(group, job)
    return path if group.endswith("_part") and path.exists() else None


def expanded_overrides(items: list[str]) -> list[str]:
    """A job's overrides with each part it selects (``+<study>_part=<job>``) replaced by what its file
    stands for (:func:`file_overrides`); the job's other overrides (given on the command line) win
    over those, in place. The job's ``name`` is left out."""
    out: dict[str, str] = {}
    for path in filter(None, map(_selected_part, items)):
        out.update((o.partition("=")[0], o) for o in file_overrides(path))
    for item in (o for o in items if _selected_part(o) is None):
        key = item.partition("=")[0]
        out[next((k for k in out if k.lstrip("+") == key.lstrip("+")), key)] = item
    return [o for o in out.values() if not o.startswith("name=")]


def part_overrides(part: dict, folder: Path) -> list[str] | None:
    """The part's overrides: those its run was launched with (``.hydra/overrides.yaml``, written by
    Hydra), else the job its study's multirun gives it (``+<sweep>_part=<job>``), each part file
    expanded (:func:`expanded_overrides`); None where neither exists. The job's ``name`` (its folder)
    is left out."""
    launched = folder / ".hydra" / "overrides.yaml"
    group = f"{part.get('sweep')}_part"
    if launched.exists():
        items = [str(o) for o in OmegaConf.load(launched)]
    elif part_file(group, part.get("job", "")).exists():
        items = [f"+{group}={part['job']}"]
    else:
        return None
    return [_shown_override(o, folder) for o in expanded_overrides(items)]


def _override(overrides: list[str] | None, key: str):
    return next((o.split("=", 1)[1] for o in overrides or () if o.startswith(f"{key}=")), None)


def _about(name: str, part: dict, overrides: list[str] | None) -> str:
    """The part's description, with what its overrides fix: an ablation's number of target syncs, the
    delay curve's number of seeds."""
    about = part["about"]
    episodes = _override(overrides, "train.episodes")
    if name.startswith("ablation") and episodes:
        period = int(_override(overrides, "agent.target_period_episodes") or 1)
        about += f" ({int(episodes) // period} target syncs over {episodes} episodes)"
    seeds = _override(overrides, "grid.seeds")
    if "curve" in part and seeds:
        about += f", {len(seeds.strip('[]').split(','))} seeds"
    return about


DELAY_AWARE = ("delay_aware", "delay_predicted")
FIGURES = ("fig_responses.png", "fig_training_reward.png", "fig_filters.png")


LQR_LABELS = {"lqr": "LQR (known model, predictor through the delay)", "lqr_no_predictor": "LQR without predictor"}


def _ci(mean, low, high) -> str:
    return f"{mean:.1f}" if low == high else f"{mean:.1f} [{low:.1f}, {high:.1f}]"


def _method_label(part: dict, method: str) -> str:
    if method in LQR_LABELS:
        return LQR_LABELS[method]
    return part.get("method_label", report.METHOD_NAMES.get(method, method))


def _displacement_rows(results: dict) -> list[dict]:
    return [r for r in report.results_rows(results) if r["quantity"] == "Peak Dis."]


def _row_cells(r: dict) -> list[str]:
    final = _ci(r["improvement"], r["improvement_low"], r["improvement_high"])
    best = _ci(r["best"], r["best_low"], r["best_high"]) if "best" in r else ""
    chance = _ci(r["chance"], r["chance_low"], r["chance_high"]) if "chance" in r else ""
    paper = f"{r['paper_improvement']:g}" if "paper_improvement" in r else ""
    return [final, best, chance, report.lqr_to_clairvoyant_cell(r), paper]


def _baseline_table(loaded: dict, spec: dict) -> list[str]:
    """Every controller on the paper's record and structure, in-sample, in one table."""
    rows = []
    for name in ("methods", *DELAY_AWARE):
        if name not in loaded:
            continue
        for r in _displacement_rows(loaded[name]):
            if r["protocol"] != "in_sample" or (name != "methods" and report.is_model_based(r["method"])):
                continue
            cells = _row_cells(r)
            if name != "methods":
                cells[-1] = ""  # the paper has no delay-aware learner
            rows.append((r["delay_s"], [f"{r['delay_s']:g}", _method_label(spec[name], r["method"]),
                                        f"{r['uncontrolled']:.2f}", *cells]))
    rows.sort(key=lambda t: t[0])
    return report.table_lines(["delay [s]", "controller", "uncontrolled peak [cm]", "final improvement %",
                   "best of training %", "chance level %", report.LQR_TO_CLAIRVOYANT, "paper %"],
                              [r for _, r in rows])


def _held_out_table(loaded: dict, spec: dict) -> list[str]:
    """Final improvement on each record never used in training or selection (one column each)."""
    cells, records = {}, []
    for name in ("methods", "synthetic_training", *DELAY_AWARE):
        if name not in loaded:
            continue
        for r in _displacement_rows(loaded[name]):
            lqr_row = report.is_model_based(r["method"])
            if r["protocol"] != "held_out" or (lqr_row and name != "methods"):
                continue
            if r["record"] not in records:
                records.append(r["record"])
            key = ("— (model-based)" if lqr_row else loaded[name]["motion"], r["delay_s"],
                   _method_label(spec[name], r["method"]))
            cells.setdefault(key, {})[r["record"]] = _ci(r["improvement"], r["improvement_low"], r["improvement_high"])
    rows = [[trained, f"{delay:g}", method, *(by_record.get(rec, "") for rec in records)]
            for (trained, delay, method), by_record in sorted(cells.items(), key=lambda kv: kv[0][1])]
    return report.table_lines(["trained on", "delay [s]", "controller", *records], rows)


def _paired_table(rows: list[dict]) -> list[str]:
    """Paired comparisons as a table; Holm's correction within each record (one family per record)."""
    if not rows:
        return ["None finished yet.", ""]
    reject = report.holm_by(rows, lambda p: p["record"])
    cells = [[p["record"], f"{p['delay_s']:g}", f"{p['method']} − {p['baseline']}",
              f"{p['mean_difference']:+.1f} [{p['low']:.1f}, {p['high']:.1f}]", f"{p['p_sign_flip']:.3g}",
              f"{p['p_wilcoxon']:.3g}", "yes" if p["significant"] else "no", "yes" if rej else "no"]
             for p, rej in zip(rows, reject)]
    return report.table_lines(["record", "delay [s]", "difference", "pp, mean [95 % CI]", "p (sign-flip)", "p (Wilcoxon)",
                   "significant at 0.05", "significant after Holm (family: the record's rows)"], cells)


def _ablation_table(loaded: dict, spec: dict) -> list[str]:
    """Each ablation against the default, paired by seed, with Holm's correction over the family."""
    rows = []
    for name, part in spec.items():
        against = part.get("against")
        if not name.startswith("ablation") or name not in loaded or not against or against["part"] not in loaded:
            continue
        for p in report.paired_across(loaded[name], loaded[against["part"]], name, against["part"],
                                      against.get("method")):
            if p["protocol"] == "in_sample":
                rows.append((name, p))
    if not rows:
        return ["No ablation has finished yet.", ""]
    reject = report.holm_by([p | {"ablation": name} for name, p in rows], lambda p: p["ablation"])
    cells = [[name.removeprefix("ablation_"), spec[name]["about"], f"{p['delay_s']:g}", p["method"].split(" (")[0],
              f"{p['mean_a']:.1f}", f"{p['mean_b']:.1f}",
              f"{p['mean_difference']:+.1f} [{p['low']:.1f}, {p['high']:.1f}]", f"{p['p_sign_flip']:.3g}",
              f"{p['p_wilcoxon']:.3g}", "yes" if rej else "no"]
             for (name, p), rej in zip(rows, reject)]
    return report.table_lines(["ablation", "change", "delay [s]", "method", "ablated final %", "default final %",
                   "ablated − default, pp", "p (sign-flip)",
                   "p (Wilcoxon)", "significant after Holm (family: the ablation's rows)"], cells)


def _winner_table(loaded: dict, spec: dict) -> list[str]:
    """Filtered minus one-step DQN, paired by seed, under the default and under every ablation.

    A filter-only ablation has no one-step runs of its own; its filtered runs are paired with the
    default one-step runs of the same seeds.
    """
    if "methods" not in loaded:
        return ["The `methods` part has not finished yet.", ""]
    rows = []
    for name in ["methods", *(n for n in spec if n.startswith("ablation") and n in loaded)]:
        res = loaded[name]
        own = {r["method"] for r in res["runs"]}
        one = res if "one_step" in own else loaded["methods"]
        records = [rec for rec, b in res["evaluations"].items() if b["protocol"] == "in_sample"]
        delays = sorted({r["delay_s"] for r in res["runs"]})
        for rec in records:
            for d in delays:
                cells = [name.removeprefix("ablation_") if name != "methods" else "default", f"{d:g}"]
                for column in ("final", "best"):
                    p = report._paired_row(rec, "in_sample", d, "filtered", "one_step", "",
                                           report.seed_reductions(res, rec, "filtered", d, column=column),
                                           report.seed_reductions(one, rec, "one_step", d, column=column))
                    cells += ([f"{p['mean_a']:.1f}", f"{p['mean_b']:.1f}",
                               f"{p['mean_difference']:+.1f} [{p['low']:.1f}, {p['high']:.1f}]",
                               f"{p['p_sign_flip']:.3g}"] if p else [""] * 4)
                rows.append(cells)
    return report.table_lines(["setting", "delay [s]", "filtered final %", "one-step final %", "final: filtered − one-step, pp",
                   "p", "filtered best %", "one-step best %", "best of training: filtered − one-step, pp", "p"], rows)


def _part_section(name: str, part: dict, results: dict, out: Path) -> list[str]:
    wall = results["timings"]["total_s"]
    folder = part["folder"]
    link = Path(os.path.relpath(folder, out)).as_posix()  # `name` where the part's run is in `out`
    overrides = f"Overrides: `{' '.join(part['overrides'])}`. " if part["overrides"] is not None else ""
    md = [f"### {name}", "", f"_{part['about']}_", "",
          (f"{overrides}Wall time {wall / 60:.1f} min "
           f"({results['n_seeds']} seeds, {results['episodes']} episodes)."), ""]
    rows = [[r["record"], r["protocol"], f"{r['delay_s']:g}", _method_label(part, r["method"]), *_row_cells(r)]
            for r in _displacement_rows(results)]
    md += report.table_lines(["record", "protocol", "delay [s]", "method", "final %", "best of training %", "chance level %",
                  report.LQR_TO_CLAIRVOYANT, "paper %"], rows)
    paired = report.paired_rows(results)
    if paired:
        md += ["Paired by seed against one-step DQN (final policy, peak displacement improvement):", ""]
        md += _paired_table(paired)
    md += [f"Full table (velocity and acceleration too): [`{link}/results.md`]({link}/results.md)", ""]
    md += [f"![{name}: {fig}]({link}/{fig})" for fig in FIGURES if (folder / fig).exists()] + [""]
    return md


def _curve_section(loaded: dict, spec: dict, out: Path) -> list[str]:
    """The delay curve's figure and its where-each-learner-stops table, from its finished parts."""
    jobs = {part["curve"]: loaded[name] for name, part in spec.items() if "curve" in part and name in loaded}
    if not jobs:
        return []
    learners, bounds = delay_curve.curve_points(jobs)
    delay_curve.figure(out / "delay_curve.png", learners, bounds)
    return ["## The delay curve", "", "Final policies (and in-sample best of training) from 0 to 10 s, beside "
            "the clairvoyant bound and the tuned LQR (parts `delay_curve_*`).", "", "![delay curve](delay_curve.png)", "",
            *delay_curve.marks_lines(learners)]


def _safe_section(loaded: dict, spec: dict) -> list[str]:
    """The safe learner's goals and levers, from its finished parts (the state lever's base is the
    delay curve's held-out part)."""
    jobs = {part["safe"]: loaded[name] for name, part in spec.items() if "safe" in part and name in loaded}
    if "held_out" not in jobs:
        return []
    held = jobs["held_out"]
    md = ["## The safe learner (`agent=safe`)", "",
          "Final policies held out, abstaining with a margin validated on synthetic motions (parts `safe_*`; "
          "details in `safe_learner.md` of `python -m jaxrl_delay.analysis.safe_learner`).", "",
          *safe_learner.goal_summary(held), *safe_learner.goal_table(held),
          "Levers, paired by seed, Holm's correction within each lever:", "",
          *safe_learner.lever_table(safe_learner.lever_rows(held, loaded.get("delay_curve_held_out")))]
    if "in_sample_0s" in jobs:
        md += ["In-sample at 0 s:", "", *safe_learner.in_sample_lines(jobs["in_sample_0s"])]
    return md


def _classic_control_section(out: Path) -> list[str]:
    """The classic-control part (``out/classic_control``, else ``classic_control`` beside ``out``:
    the runs :mod:`jaxrl_delay.analysis.classic_control` reads), with its headings one level down;
    nothing where it holds no run that module reads."""
    folder = out / CLASSIC_CONTROL
    if not folder.exists():
        folder = out.parent / CLASSIC_CONTROL
    try:
        studies = classic_control.load(folder)
    except FileNotFoundError:
        return []
    if not studies:
        return []
    text = classic_control.markdown(studies)
    body = text.split("\n", 1)[1].replace("\n## ", "\n### ")
    return ["## Classic control under action delays (part `classic_control`)", body, ""]


def resolved_parts(out: Path, spec: dict) -> dict[str, dict]:
    """Each part of ``spec`` with its run's ``folder``, its ``overrides`` and its full ``about``."""
    parts = {}
    for name, part in spec.items():
        folder = part_folder(out, name, part)
        overrides = part_overrides(part, folder)
        parts[name] = {**part, "folder": folder, "overrides": overrides, "about": _about(name, part, overrides)}
    return parts


def write_study(out: Path, spec: dict | None = None, command: str | None = None) -> Path:
    """``out/study.md`` from every part of ``spec`` (default: :data:`PARTS`) that has finished (a part
    not yet run is listed as such)."""
    spec = resolved_parts(Path(out), PARTS if spec is None else spec)
    loaded = {name: report.load_run(part["folder"]) for name, part in spec.items()
              if (part["folder"] / "results.json").exists()}
    total = sum(r["timings"]["total_s"] for r in loaded.values())
    some = next(iter(loaded.values()), None)
    md = ["# jaxrl_delay study", "",
          f"Measured wall time of all parts: {total / 60:.1f} min (each job's machine is in its versions.json)"
          + (f"; {some['n_seeds']} seeds, {some['episodes']} episodes per run." if some else "."), "",
          "All numbers are peak-displacement improvements, 100 (1 − controlled / uncontrolled) %, as mean and "
          "95 % bootstrap interval over seeds. 'Final' is the policy at the end of training; 'best of training' "
          "is the best greedy evaluation during training, selected on the training record; 'chance level' is "
          "that same selection over as many untrained networks. Paired tests: sign-flip permutation (exact) and "
          "Wilcoxon signed-rank on the per-seed differences.", "",
          *([f"Regenerate every part and this report: `{command}` (finished parts are read, not rerun).", ""]
            if command else []),
          "## Every controller, in-sample (paper_matched, trained and scored on Lucerne 260)", "",
          f"'{report.LQR_TO_CLAIRVOYANT}' places a learner's final and best-of numbers between the tuned LQR "
          "(0: the LQR with the exact predictor, its force price tuned on the training record, a strong causal "
          "baseline, not a bound) and the clairvoyant bound (1: the best plan for the record known in advance, "
          "which no causal controller can beat); above 0 is above the tuned LQR.", "",
          *_baseline_table(loaded, spec),
          "## Held-out records", "", *_held_out_table(loaded, spec),
          "## Paired comparisons", ""]
    if "methods" in loaded:
        md += ["Each learner against one-step DQN on the same seeds (the `methods` part):", "",
               *_paired_table(report.paired_rows(loaded["methods"]))]
    for name in DELAY_AWARE:
        if name in loaded and "methods" in loaded:
            md += [f"`{name}` ({_method_label(spec[name], 'one_step')}) against one-step DQN, same seeds:", "",
                   *_paired_table(report.paired_across(loaded[name], loaded["methods"], name, "methods",
                                                       "one_step"))]
    md += ["## Best of training against the chance level", "",
           "Each seed's best-of-training number against the same selection over as many untrained networks "
           "(same seed): where the difference is not significant, luck explains the best-of number.", ""]
    md += _paired_table([p for name in ("methods", *DELAY_AWARE) if name in loaded
                         for p in report.best_vs_chance_rows(loaded[name])])
    md += ["## Ablations (each against the default run of the same seeds, in-sample)", "",
           *_ablation_table(loaded, spec),
           "## Which method wins, under the default and under each ablation (in-sample, paired by seed)", "",
           *_winner_table(loaded, spec), *_curve_section(loaded, spec, out), *_safe_section(loaded, spec),
           *_classic_control_section(out), "## Parts", ""]
    for name, part in spec.items():
        if name in loaded:
            md += _part_section(name, part, loaded[name], out)
        else:
            md += [f"### {name}", "", f"_{part['about']}_", "", "not run yet (no results.json)", ""]
    path = out / "study.md"
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text("\n".join(md))
    tmp.replace(path)
    return path


def command(out: Path) -> str:
    """The line that regenerates every part of the study in ``out`` (the delay curve's and the safe
    learner's beside it) and its report."""
    return regenerate_command("study", {"study": out, "delay_curve": out.parent / "delay_curve",
                                        "safe_learner": out.parent / "safe_learner"}, shown(out))


class Report(ReportCallback):
    """Renders ``study.md`` when the multirun of ``sweeps/study.yaml`` ends."""

    def render(self, folder: Path) -> Path:
        return write_study(folder, PARTS, command(folder))


def main(argv=None):
    args = parse_folders(folders_parser(__doc__.splitlines()[0], "study"), argv, "study")
    for out in args.folders:
        print(f"report: {write_study(out, PARTS, command(out))}")


if __name__ == "__main__":
    main()
