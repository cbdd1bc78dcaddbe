"""The classic-control study's report: tables, paired tests and learning curves from finished runs.

    python -m jaxrl_delay -m experiment=classic_control_cartpole   # the runs
    python -m jaxrl_delay -m experiment=classic_control_acrobot
    python -m jaxrl_delay.analysis.classic_control [multirun/classic_control]   # this report

reads every finished run folder below the folder given (``results.csv``, ``results.json`` and
``figure_data.npz`` of ``python -m jaxrl_delay env=gymnax ...`` runs), groups them by env, and
writes ``classic_control.md``, ``classic_control.csv`` and ``learning_curves.png`` there. A
*learner* is a run's target method on the plain delayed observation, or its agent (``agent.name``)
where it observes more (``delay_aware``: the augmented state). For each env, delay and learner:

* **final**: the mean greedy return of the final policy over the final evaluation episodes per
  seed, then the mean over seeds with a 95 % bootstrap interval;
* **best of training**: each seed's best greedy evaluation during training, selected and reported
  on the same evaluation episodes (in-sample), beside its **chance level**: the same selection over
  as many different untrained networks, scored on the same episodes;
* **paired tests** by seed (sign-flip, Holm within each comparison over its delays) on the final
  return, for the pairs of :data:`PAIRS` that the runs have.

This module reads results files and writes text and a figure; it does not import jax.
"""

from __future__ import annotations

from pathlib import Path

from .. import stats
from ..files import write_text_atomic
from . import cli
from . import frame as F
from .figures import figure_return_grid
from .labels import label
from . import tables
from .paired import compare
from .tables import holm_by

# Each question is asked of both augmented states (the paper's 40-40 network and one sized for its inputs),
# so that a conclusion against the augmented state holds against the stronger of the two.
PAIRS = [("filtered", "one_step"), ("filtered", "delay_shifted"), ("filtered", "delay_aware"),
         ("filtered", "delay_aware_wide"), ("delay_shifted", "one_step"), ("delay_shifted", "delay_aware"),
         ("delay_shifted", "delay_aware_wide"), ("delay_aware", "one_step"), ("delay_aware_wide", "one_step"),
         ("delay_aware_wide", "delay_aware"), ("n_step", "one_step"),
         ("bpql", "sac"), ("bpql", "sac_augmented"), ("sac_augmented", "sac"), ("td3_augmented", "td3")]


PLAIN = ("one_step", "sac", "td3")  # the plain learners on the delayed observation, per env


def learner_of(agent: str, observe: str, method: str, learner: str = "dqn") -> str:
    """A run's learner: a DQN's method on the plain observation, else its agent (a DQN that observes
    more, or a continuous learner: ``sac``, ``sac_augmented``, ``bpql``, ...)."""
    return method if observe == "paper" and learner in ("dqn", "") else agent


def load(folder: Path) -> dict[str, dict]:
    """``{env: {"frame": the learned rows of every run, with a learner column, "curves": {(learner,
    delay, seed): (env_steps, greedy returns)}, "env_steps": budget, "speeds": [...]}}`` from every
    finished gymnax run folder below ``folder`` (delays in env steps). Runs of one env must share the
    budget and the evaluation points, and no (learner, delay, seed) may repeat."""
    folders = F.below(folder)
    if not folders:
        raise FileNotFoundError(f"{folder}: no finished run folder (results.csv) below it; run the study first "
                                "(python -m jaxrl_delay -m experiment=classic_control_cartpole)")
    runs = {job: r for job, r in F.summaries(folders).items() if r.get("delay_unit") == "steps"}
    if not runs:
        raise FileNotFoundError(f"{folder}: no finished gymnax run below it")
    table = F.load({job: folders[job] for job in runs})
    table = table[table.learner != ""].copy()
    table["learner_label"] = [learner_of(a, o, m, n) for a, o, m, n in
                              zip(table.agent, table.observe, table.method, table.learner)]
    found: dict[str, dict] = {}
    for job, results in runs.items():
        env = results["env"]
        study = found.setdefault(env, {"jobs": [], "curves": {}, "env_steps": results["env_steps"],
                                       "eval_slots": results["eval_slots"], "speeds": []})
        for key in ("env_steps", "eval_slots"):
            if results[key] != study[key]:
                raise ValueError(f"{folders[job]}: {key} {results[key]} differs from the other {env} runs' "
                                 f"{study[key]}")
        rows = table[table.job == job]
        again = sorted(set(zip(rows.learner_label, rows.delay, rows.seed)) & set(study["curves"]))
        if again:
            raise ValueError(f"{folders[job]}: runs {again[:3]} are already in another {env} run folder")
        steps, returns = F.learning_curves(folders[job])
        for i, run in enumerate(results["runs"]):
            key = learner_of(results["agent"], results["observe"], run["method"], results.get("learner", "dqn"))
            study["curves"][(key, run["delay"], run["seed"])] = (steps, returns[i])
        study["jobs"].append(job)
        study["speeds"].append((results["agent"], len(results["runs"]), results["timings"]["env_steps_per_s"]))
    return {env: {**s, "frame": table[table.job.isin(s.pop("jobs"))]} for env, s in found.items()}


def _values(frame, learner: str, delay, policy: str) -> dict[int, float]:
    sel = frame[(frame.learner_label == learner) & (frame.delay == delay) & (frame.policy == policy)
                & (frame.metric == "return")]
    return dict(zip(sel.seed.astype(int), sel.value))


def _axes(frame):
    return list(dict.fromkeys(frame.learner_label)), sorted(set(frame.delay))


def summary_rows(env: str, study: dict) -> list[dict]:
    """One row per (delay, learner): final, best of training and chance level, with intervals."""
    frame = study["frame"]
    learners, delays = _axes(frame)
    rows = []
    for delay in delays:
        for learner in learners:
            final = _values(frame, learner, delay, "final")
            if not final:
                continue
            seeds = sorted(final)
            row = {"env": env, "delay": delay, "learner": learner, "n": len(seeds),
                   "final": stats.bootstrap_ci([final[s] for s in seeds])}
            for policy in ("best", "chance"):
                values = _values(frame, learner, delay, policy)
                row[policy] = stats.bootstrap_ci([values[s] for s in seeds])
            rows.append(row)
    return rows


def paired_rows(env: str, study: dict) -> list[dict]:
    """The pairs of :data:`PAIRS` present in the runs, at every delay, on the final return."""
    frame = study["frame"]
    learners, delays = _axes(frame)
    out = [{"env": env, "delay": delay, "a": a, "b": b, **p} for a, b in PAIRS if a in learners and b in learners
           for delay in delays if (p := compare(_values(frame, a, delay, "final"), _values(frame, b, delay, "final")))]
    # One family per question: a pair's comparisons at every delay (with 10 seeds the exact sign-flip
    # test's smallest p is 0.002, so a family of more than 25 tests could never reject).
    for row, reject in zip(out, holm_by(out, lambda r: (r["env"], r["a"], r["b"]))):
        row["significant_holm"] = reject
    return out


def name(learner: str) -> str:
    """A learner's name: a DQN target's (``one-step DQN``) or an agent's."""
    return label(learner, agent=learner)


def verdict(pairs: list[dict], a: str, b: str) -> str:
    """One sentence: where ``a`` is significantly above or below ``b`` (Holm), and where neither."""
    rows = [p for p in pairs if p["a"] == a and p["b"] == b]
    groups = {"better": [], "worse": [], "not different": []}
    for p in rows:
        found = ("better" if p["mean_difference"] > 0 else "worse") if p["significant_holm"] else "not different"
        groups[found].append(f"{p['delay']:g} ({p['mean_difference']:+.1f})")
    parts = [f"{found} at delays {', '.join(v)}" for found, v in groups.items() if v]
    return f"{name(a)} against {name(b)} (final return, difference in brackets): " + "; ".join(parts) + "."


def delay_free_lines(rows: list[dict]) -> list[str]:
    """Against the delay-free learner: at each delay, the best final return beside the plain learner
    (one-step DQN, or SAC, or TD3) at delay 0."""
    free = next((r for plain in PLAIN for r in rows if r["delay"] == 0 and r["learner"] == plain), None)
    if free is None:
        return []
    out = [f"Against the delay-free learner ({name(free['learner'])} at delay 0: {free['final'].format(1)}), the "
           "best final return at each delay:", ""]
    for delay in sorted({r["delay"] for r in rows} - {0}):
        best = max((r for r in rows if r["delay"] == delay), key=lambda r: r["final"].mean)
        out.append(f"- delay {delay:g}: {name(best['learner'])} {best['final'].format(1)}, "
                   f"{best['final'].mean - free['final'].mean:+.1f} against the delay-free learner")
    return [*out, ""]


def markdown(studies: dict[str, dict]) -> str:
    lines = ["# Classic control under action delays", "",
             "Written by `python -m jaxrl_delay.analysis.classic_control <folder>` from the finished runs below",
             "the folder (each with its `results.csv`, `results.json` and resolved config). Returns are greedy-policy",
             "episode returns; brackets are 95 % bootstrap intervals over seeds. 'chance level' is the best-of",
             "selection applied to as many different untrained networks as there were evaluations. Paired tests are",
             "sign-flip tests by seed on the final return, Holm-corrected within each comparison over its delays.", ""]
    for env, study in studies.items():
        rows, pairs = summary_rows(env, study), paired_rows(env, study)
        lines += [f"## {env}", "",
                  f"{rows[0]['n']} seeds, {study['env_steps']:,} env steps per run; training at "
                  + ", ".join(f"{speed:,.0f} env-steps/s (agent {agent}, {runs} runs)"
                              for agent, runs, speed in study["speeds"]) + ".", "",
                  "| delay (steps) | learner | final | best of training | chance level |", "|---|---|---|---|---|"]
        for r in rows:
            lines.append(f"| {r['delay']:g} | {name(r['learner'])} | {r['final'].format(1)} | {r['best'].format(1)} "
                         f"| {r['chance'].format(1)} |")
        lines += ["", "| delay | comparison | difference | p (sign-flip) | Holm |", "|---|---|---|---|---|"]
        for p in pairs:
            lines.append(f"| {p['delay']:g} | {name(p['a'])} − {name(p['b'])} | "
                         f"{tables.difference(p)} | "
                         f"{p['p_sign_flip']:.3f} "
                         f"| {'significant' if p['significant_holm'] else 'not significant'} |")
        present = [(a, b) for a, b in PAIRS if any(p["a"] == a and p["b"] == b for p in pairs)]
        lines += ["", *[f"- {verdict(pairs, a, b)}" for a, b in present], "", *delay_free_lines(rows)]
    return "\n".join(lines)


def csv_text(studies: dict[str, dict]) -> str:
    return tables.csv_text(["env", "delay", "learner", "n", "final", "final_low", "final_high", "best", "best_low",
                            "best_high", "chance", "chance_low", "chance_high"],
                           [[env, f"{r['delay']:g}", r["learner"], r["n"],
                             *(f"{getattr(r[c], k):.3f}" for c in ("final", "best", "chance")
                               for k in ("mean", "low", "high"))]
                            for env, study in studies.items() for r in summary_rows(env, study)], lineterminator="\n")


def write(folder: Path, figures: bool = True) -> dict[str, dict]:
    folder = Path(folder)
    studies = load(folder)
    write_text_atomic(folder / "classic_control.md", markdown(studies))
    write_text_atomic(folder / "classic_control.csv", csv_text(studies))
    if figures:
        figure_return_grid(folder / "learning_curves.png", {env: s["curves"] for env, s in studies.items()})
    return studies


def render(folder: Path, args) -> Path:
    try:
        write(folder, figures=not args.no_figures)
    except (FileNotFoundError, KeyError, ValueError) as err:
        raise SystemExit(f"error: {err}") from None
    return folder / "classic_control.md"


Report, main = cli.report(__name__, __doc__, "classic_control", render,
                          [("--no-figures", dict(action="store_true", help="the tables only"))])


if __name__ == "__main__":
    main()
