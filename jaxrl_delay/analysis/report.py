"""Tables and figures from finished results. Reads results; never reaches into training.

The results table follows the paper's layout (uncontrolled, controlled and improvement for
peak displacement, velocity and acceleration, per method and delay) with, for every number
over seeds, the mean and a 95 % bootstrap interval. Beside the final policy it gives the
best of training (selected on the training record) and the chance level: the same best-of
selection applied to as many untrained networks as there were evaluations.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from .. import stats
from ..files import write_text_atomic
from ..run.results_table import BOUND_BLOCK_METHODS, REFERENCE_METHODS

# The paper's Tables 2-4 ("Original" = one-step DQN, "Enhanced" = filtered), in its units:
# displacement cm, velocity m/s, acceleration m/s^2; improvement in percent.
PAPER = {
    ("one_step", 0.0): {"displacement": (4.39, 4.06, 7.1), "velocity": (0.91, 0.83, 8.7), "acceleration": (22.97, 16.84, 26.7)},
    ("filtered", 0.0): {"displacement": (4.39, 2.36, 46.1), "velocity": (0.91, 0.54, 41.0), "acceleration": (22.97, 14.28, 37.8)},
    ("one_step", 5.0): {"displacement": (4.39, 4.24, 3.4), "velocity": (0.91, 0.85, 6.5), "acceleration": (22.93, 20.0, 12.8)},
    ("filtered", 5.0): {"displacement": (4.39, 3.06, 30.2), "velocity": (0.91, 0.62, 32.2), "acceleration": (22.93, 16.38, 28.5)},
    ("one_step", 10.0): {"displacement": (4.39, 4.37, 0.41), "velocity": (0.91, 0.89, 1.81), "acceleration": (22.93, 22.31, 2.70)},
    ("filtered", 10.0): {"displacement": (4.39, 3.15, 28.2), "velocity": (0.91, 0.66, 26.9), "acceleration": (22.93, 17.65, 23.0)},
}

METHOD_NAMES = {
    "clairvoyant": "clairvoyant bound (record known in advance)",
    "lqr_tuned": "tuned LQR (exact predictor, force price tuned on the training record)",
    "lqr_tuned_continuous": "tuned LQR, continuous force (exact predictor, clipped)",
    "one_step": "one-step DQN (paper: original)",
    "n_step": "n-step DQN",
    "delay_shifted": "delay-shifted n-step DQN",
    "filtered": "filtered DQN (paper: enhanced)",
}


def method_labels(learner: str = "dqn") -> dict:
    """The display names of the methods for ``learner`` (``dqn``: the paper's names; ``td3``, ``sac``:
    the same targets on that learner, without the paper's labels, which are DQN's)."""
    if learner in ("", "dqn"):
        return METHOD_NAMES
    name = learner.upper()
    return {**METHOD_NAMES, "one_step": f"one-step {name}", "n_step": f"n-step {name}",
            "delay_shifted": f"delay-shifted n-step {name}", "filtered": f"filtered {name}"}

# (label, metric key, display scale, unit)
QUANTITIES = (
    ("Peak Dis.", "displacement", 100.0, "cm"),
    ("Peak Vel.", "velocity", 1.0, "m/s"),
    ("Peak Acc.", "acceleration", 1.0, "m/s^2"),
)


REFERENCES = BOUND_BLOCK_METHODS  # eval.bounds: the clairvoyant bound, the tuned LQR
MODEL_BASED = (*REFERENCE_METHODS, *REFERENCES)


def is_model_based(method: str) -> bool:
    """The LQR rows, the tuned LQR and the clairvoyant bound: the same in every job that shares the
    structure, records and delays."""
    return method in MODEL_BASED


POLICY_BLOCKS = {"final": "final", "best": "best", "chance": "chance", "abstaining": "calibrated"}


def evaluations_from_table(frame, runs: list[dict]) -> dict:
    """A run's evaluation blocks, pivoted from its results table (``results.csv``): per record its
    protocol, each policy's metrics in run order, the uncontrolled, LQR, tuned-LQR and clairvoyant rows (the shape
    :func:`results_rows` and the study reports read)."""
    position = {(r["method"], float(_run_delay(r)), int(r["seed"])): i for i, r in enumerate(runs)}
    out: dict = {}
    for record, rows in frame.groupby("record", sort=False):
        block = out.setdefault(record, {"protocol": rows.protocol.iloc[0]})
        learned = rows[rows.learner != ""]
        for (policy, metric), sel in learned.groupby(["policy", "metric"], sort=False):
            values = [None] * len(runs)
            for method, delay, seed, value in zip(sel.method, sel.delay, sel.seed, sel.value):
                values[position[(method, float(delay), int(seed))]] = float(value)
            if metric == "selected_at_slot":
                block["best_episode"] = values
            elif metric != "margin":  # the chosen margins stay in results.json's calibration block
                block.setdefault(POLICY_BLOCKS[policy], {})[metric] = values
        for method, delay, metric, value in zip(*(rows[rows.learner == ""][c] for c in
                                                   ("method", "delay", "metric", "value"))):
            key, value = str(float(delay)), float(value)
            if method == "uncontrolled":
                block.setdefault("uncontrolled", {})[metric] = value
            elif method in REFERENCES:
                reference = block.setdefault("bounds", {}).setdefault(key, {})
                if metric == "uncontrolled_peak_displacement":
                    reference[metric] = value
                else:
                    reference.setdefault(method, {})[metric] = value
            else:
                block.setdefault(method, {}).setdefault(key, {})[metric] = value
    return out


def load_run(folder: Path) -> dict:
    """A finished run folder's results: ``results.json``, with its evaluations taken from the run's
    results table (``results.csv``) where it has one (a folder that predates the table keeps
    results.json's own). Old row and key names read under the current ones
    (:data:`jaxrl_delay.run.results_table.LEGACY_NAMES`)."""
    from ..run.results_table import RESULTS_CSV, is_table, load_results, read

    folder = Path(folder)
    results = load_results(folder)
    table = folder / RESULTS_CSV
    if table.exists() and is_table(table) and results.get("kind", "structural") == "structural":
        from_table = evaluations_from_table(read(folder / RESULTS_CSV), results["runs"])
        for record, block in results["evaluations"].items():
            extra = {k: v for k, v in block.items() if k in ("calibration", "best_selected_on")}
            results["evaluations"][record] = {**from_table[record], **extra}
    return results


def _metric(key: str, acceleration: str) -> str:
    if key == "acceleration":
        return f"peak_{acceleration}_acceleration"
    return f"peak_{key}"


def _interval(values, seed=0) -> stats.Interval:
    return stats.bootstrap_ci(np.asarray(values, dtype=np.float64), seed=seed)


def results_rows(results: dict) -> list[dict]:
    """One row per (protocol/record, method, delay, quantity): the numbers of the table."""
    rows = []
    acc = results["acceleration"]
    runs = results["runs"]
    methods = list(dict.fromkeys(r["method"] for r in runs))
    delays = list(dict.fromkeys(r["delay_s"] for r in runs))
    for record, block in results["evaluations"].items():
        unc = block["uncontrolled"]
        for delay in delays:
            for label, key, scale, unit in QUANTITIES:
                metric = _metric(key, acc)
                u = unc[metric]
                for ctrl_name in ("lqr", "lqr_no_predictor"):
                    if ctrl_name in block and str(delay) in block[ctrl_name]:
                        c = block[ctrl_name][str(delay)][metric]
                        rows.append(dict(record=record, protocol=block["protocol"], method=ctrl_name, delay_s=delay,
                                         quantity=label, unit=unit, uncontrolled=u * scale,
                                         controlled=c * scale, controlled_low=c * scale, controlled_high=c * scale,
                                         improvement=100 * (1 - c / u), improvement_low=100 * (1 - c / u),
                                         improvement_high=100 * (1 - c / u), n=1))
                if key == "displacement" and str(delay) in block.get("bounds", {}):
                    rows += reference_rows(record, block, delay, label, scale, unit)
                for method in methods:
                    idx = [i for i, r in enumerate(runs) if r["method"] == method and r["delay_s"] == delay]
                    final = np.asarray(block["final"][metric])[idx]
                    ci_c = _interval(final * scale)
                    ci_i = _interval(100 * (1 - final / u))
                    row = dict(record=record, protocol=block["protocol"], method=method, delay_s=delay,
                               quantity=label, unit=unit, uncontrolled=u * scale,
                               controlled=ci_c.mean, controlled_low=ci_c.low, controlled_high=ci_c.high,
                               improvement=ci_i.mean, improvement_low=ci_i.low, improvement_high=ci_i.high,
                               n=len(idx))
                    for column in ("best", "chance", "calibrated"):  # beside the final policy, where the block has them
                        if column in block:
                            ci = _interval(100 * (1 - np.asarray(block[column][metric])[idx] / u))
                            row.update({column: ci.mean, f"{column}_low": ci.low, f"{column}_high": ci.high})
                            if column == "best":
                                row["best_selected_on"] = block["best_selected_on"]
                    if key == "displacement":
                        row.update(lqr_to_clairvoyant(block, delay, row))
                    # The paper's numbers are its DQN's: beside DQN rows only.
                    paper = PAPER.get((method, float(delay))) \
                        if block["protocol"] == "in_sample" and results.get("learner", "dqn") == "dqn" else None
                    if paper:
                        pu, pc, pi = paper[key]
                        row.update(paper_uncontrolled=pu, paper_controlled=pc, paper_improvement=pi)
                    rows.append(row)
    return rows


def reference_rows(record: str, block: dict, delay, label: str, scale: float, unit: str) -> list[dict]:
    """The clairvoyant bound's and the tuned LQR's rows (peak displacement only: what both minimise)."""
    b = block["bounds"][str(delay)]
    u = b["uncontrolled_peak_displacement"]
    rows = []
    for name in REFERENCES:
        if name not in b:  # a run folder written before the continuous tuned LQR
            continue
        c = b[name]["peak_displacement"]
        impr = 100 * (1 - c / u)
        rows.append(dict(record=record, protocol=block["protocol"], method=name, delay_s=delay, quantity=label,
                         unit=unit, uncontrolled=u * scale, controlled=c * scale, controlled_low=c * scale,
                         controlled_high=c * scale, improvement=impr, improvement_low=impr, improvement_high=impr, n=1))
    return rows


def reference_improvement(block: dict, delay, name: str) -> float | None:
    """The peak-displacement improvement [%] of reference ``name`` (``lqr_tuned``, ``lqr_tuned_continuous``,
    ``clairvoyant``) at ``delay``, if the block has it."""
    b = block.get("bounds", {}).get(str(delay))
    if b is None or name not in b:
        return None
    return 100 * (1 - b[name]["peak_displacement"] / b["uncontrolled_peak_displacement"])


def lqr_and_clairvoyant(block: dict, delay) -> tuple[float, float] | None:
    """(tuned LQR, clairvoyant bound) peak-displacement improvement [%] at ``delay``, if the block has them."""
    tuned = reference_improvement(block, delay, "lqr_tuned")
    return None if tuned is None else (tuned, reference_improvement(block, delay, "clairvoyant"))


LQR_TO_CLAIRVOYANT = "tuned LQR (0) to clairvoyant (1): final / best"  # the column of lqr_to_clairvoyant_cell


def lqr_to_clairvoyant_cell(row: dict) -> str:
    """A row's :data:`LQR_TO_CLAIRVOYANT` cell: ``final / best`` (whichever it has), two decimals."""
    return " / ".join(f"{row[k]:.2f}" for k in ("lqr_to_clairvoyant_final", "lqr_to_clairvoyant_best") if k in row)


def holm_by(rows: list[dict], family) -> list[bool]:
    """Holm's correction of the sign-flip p-values within each family (``family(row)`` names it)."""
    reject = [False] * len(rows)
    for fam in dict.fromkeys(family(p) for p in rows):
        idx = [i for i, p in enumerate(rows) if family(p) == fam]
        for i, rej in zip(idx, stats.holm_bonferroni([rows[i]["p_sign_flip"] for i in idx])):
            reject[i] = bool(rej)
    return reject


def lqr_to_clairvoyant(block: dict, delay, row: dict) -> dict:
    """Where the final and best-of improvements sit between the tuned LQR and the clairvoyant bound:
    0 at the tuned LQR, 1 at the clairvoyant bound (above 0: above the tuned LQR, which a learner
    can be; above 1 cannot happen)."""
    pair = lqr_and_clairvoyant(block, delay)
    if pair is None or pair[1] - pair[0] <= 1e-9:
        return {}
    tuned, clairvoyant = pair
    out = {"lqr_to_clairvoyant_final": (row["improvement"] - tuned) / (clairvoyant - tuned)}
    if "best" in row:
        out["lqr_to_clairvoyant_best"] = (row["best"] - tuned) / (clairvoyant - tuned)
    return out


def seed_reductions(results: dict, record: str, method: str, delay: float,
                    metric_key: str = "displacement", column: str = "final") -> dict[int, float]:
    """Each seed's peak improvement (%) of ``method`` at ``delay`` on ``record``.

    ``column``: ``final`` (the policy at the end of training), ``calibrated`` (the final policy
    abstaining with its validated margin), ``best`` (best of training) or ``chance`` (the same
    best-of selection over untrained networks).
    """
    block = results["evaluations"][record]
    if column not in block:  # e.g. no best-of on a held-out record
        return {}
    metric = _metric(metric_key, results["acceleration"])
    final = np.asarray(block[column][metric])
    u = block["uncontrolled"][metric]
    return {r["seed"]: float(100 * (1 - final[i] / u)) for i, r in enumerate(results["runs"])
            if r["method"] == method and r["delay_s"] == delay}


def _paired_row(record, protocol, delay, method, baseline, metric, a: dict, b: dict) -> dict | None:
    """Pair ``a`` and ``b`` (seed -> value) on their common seeds; None if they share none."""
    seeds = sorted(set(a) & set(b))
    if not seeds:
        return None
    comp = stats.paired_comparison([a[s] for s in seeds], [b[s] for s in seeds])
    return dict(record=record, protocol=protocol, delay_s=delay, method=method, baseline=baseline, metric=metric,
                mean_a=float(np.mean([a[s] for s in seeds])), mean_b=float(np.mean([b[s] for s in seeds])),
                summary=comp.summary(method, baseline, unit="pp"), mean_difference=comp.mean_difference,
                low=comp.interval.low, high=comp.interval.high, p_sign_flip=comp.p_value,
                p_wilcoxon=comp.wilcoxon_p, n=comp.n, significant=comp.significant, direction=comp.direction)


def paired_rows(results: dict, baseline: str = "one_step", metric_key: str = "displacement") -> list[dict]:
    """Each method against the baseline, paired by seed, on the final policy's reduction."""
    out = []
    runs = results["runs"]
    methods = list(dict.fromkeys(r["method"] for r in runs))
    delays = list(dict.fromkeys(r["delay_s"] for r in runs))
    if baseline not in methods:
        return out
    metric = _metric(metric_key, results["acceleration"])
    for record, block in results["evaluations"].items():
        for delay in delays:
            base = seed_reductions(results, record, baseline, delay, metric_key)
            for method in methods:
                if method == baseline:
                    continue
                row = _paired_row(record, block["protocol"], delay, method, baseline, metric,
                                  seed_reductions(results, record, method, delay, metric_key), base)
                if row:
                    out.append(row)
    return out


def best_vs_chance_rows(results: dict, metric_key: str = "displacement") -> list[dict]:
    """Best of training against the chance level, paired by seed: is a best-of number more than luck?"""
    out = []
    metric = _metric(metric_key, results["acceleration"])
    methods = list(dict.fromkeys(r["method"] for r in results["runs"]))
    delays = list(dict.fromkeys(r["delay_s"] for r in results["runs"]))
    for record, block in results["evaluations"].items():
        if "best" not in block or "chance" not in block:
            continue
        for delay in delays:
            for method in methods:
                row = _paired_row(record, block["protocol"], delay, f"{method} best of training", "chance level",
                                  metric, seed_reductions(results, record, method, delay, metric_key, "best"),
                                  seed_reductions(results, record, method, delay, metric_key, "chance"))
                if row:
                    out.append(row)
    return out


def paired_across(results: dict, reference: dict, label: str, reference_label: str,
                  reference_method: str | None = None, metric_key: str = "displacement") -> list[dict]:
    """Runs of one job against runs of another (an ablation against the default), paired by seed.

    Every (record, delay, method) of ``results`` that ``reference`` also has is compared with the
    reference's ``reference_method`` (the same method if None) on the seeds both ran. Seeds share
    their random streams across jobs (``train.run_key``), so the pairs differ only in the ablated
    setting.
    """
    out = []
    metric = _metric(metric_key, results["acceleration"])
    methods = list(dict.fromkeys(r["method"] for r in results["runs"]))
    delays = list(dict.fromkeys(r["delay_s"] for r in results["runs"]))
    for record, block in results["evaluations"].items():
        if record not in reference["evaluations"]:
            continue
        for delay in delays:
            for method in methods:
                ref_method = reference_method or method
                row = _paired_row(record, block["protocol"], delay, f"{method} ({label})",
                                  f"{ref_method} ({reference_label})", metric,
                                  seed_reductions(results, record, method, delay, metric_key),
                                  seed_reductions(reference, record, ref_method, delay, metric_key))
                if row:
                    out.append(row)
    return out


def _fmt(mean, low, high, digits=2):
    if mean is None or (isinstance(mean, float) and np.isnan(mean)):
        return ""
    if low == high:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def table_lines(header: list[str], rows) -> list[str]:
    """A Markdown table (header, rule, one line per row of cells) and a blank line, as lines."""
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(str(c) for c in row) + " |" for row in rows), ""]


def markdown_table(rows: list[dict], labels: dict = METHOD_NAMES) -> str:
    buf = io.StringIO()
    records = list(dict.fromkeys((r["record"], r["protocol"]) for r in rows))
    for record, protocol in records:
        sel = [r for r in rows if r["record"] == record]
        label = {
            "in_sample": "in-sample (trained and scored on this record, the paper's protocol)",
            "training_reference": "a reference draw from the synthetic training distribution (selection record)",
        }.get(protocol, "held-out (never used in training or selection)")
        abstaining = any("calibrated" in r for r in sel)
        buf.write(f"\n### {record} — {label}\n\n")
        buf.write("| delay [s] | method | quantity | uncontrolled | controlled (final) | improvement % (final) "
                  + ("| final, abstaining (validated margin) % " if abstaining else "")
                  + f"| best of training % | chance level % | {LQR_TO_CLAIRVOYANT} | "
                  "paper: unc. / ctrl. / impr. % |\n")
        buf.write("|---|---|---|---|---|---|---|---|---|---|" + ("---|" if abstaining else "") + "\n")
        for r in sel:
            paper = ""
            if "paper_uncontrolled" in r:
                paper = f"{r['paper_uncontrolled']:g} / {r['paper_controlled']:g} / {r['paper_improvement']:g}"
            best = _fmt(r.get("best"), r.get("best_low"), r.get("best_high"), 1) if "best" in r else ""
            chance = _fmt(r.get("chance"), r.get("chance_low"), r.get("chance_high"), 1) if "chance" in r else ""
            between = lqr_to_clairvoyant_cell(r)
            buf.write(
                f"| {r['delay_s']:g} | {labels.get(r['method'], r['method'])} | {r['quantity']} [{r['unit']}] "
                f"| {r['uncontrolled']:.3g} | {_fmt(r['controlled'], r['controlled_low'], r['controlled_high'], 3)} "
                f"| {_fmt(r['improvement'], r['improvement_low'], r['improvement_high'], 1)} "
                + (f"| {_fmt(r.get('calibrated'), r.get('calibrated_low'), r.get('calibrated_high'), 1)} "
                   if abstaining else "")
                + f"| {best} | {chance} "
                f"| {between} | {paper} |\n"
            )
    return buf.getvalue()


def write_csv(path: Path, rows: list[dict]) -> None:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=keys)
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(path, buf.getvalue())


# ----------------------------------------------------------------------------- figures


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _run_delay(run: dict):
    return run["delay"] if "delay" in run else run["delay_s"]  # archived runs name it delay_s


def figure_bands(path: Path, runs: list[dict], values, x, *, unit: str, xlabel: str, ylabel: str,
                 width: float = 4.5, labels: dict = METHOD_NAMES) -> None:
    """``values`` (runs, points) against ``x``: per method the mean over seeds and its 2.5-97.5 %
    band, one panel per delay."""
    plt = _plt()
    methods = list(dict.fromkeys(r["method"] for r in runs))
    delays = list(dict.fromkeys(_run_delay(r) for r in runs))
    fig, axes = plt.subplots(1, len(delays), figsize=(width * len(delays), 3.4), squeeze=False, sharey=True)
    values = np.asarray(values)
    for ax, delay in zip(axes[0], delays):
        for method in methods:
            idx = [i for i, r in enumerate(runs) if r["method"] == method and _run_delay(r) == delay]
            curve = values[idx]
            mean = curve.mean(axis=0)
            lo, hi = np.percentile(curve, [2.5, 97.5], axis=0) if len(idx) > 1 else (mean, mean)
            ax.plot(x, mean, label=labels.get(method, method))
            ax.fill_between(x, lo, hi, alpha=0.2)
        ax.set_title(f"delay {delay:g} {unit}")
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def figure_training_reward(path: Path, runs: list[dict], history: dict) -> None:
    """Average reward per episode during training, mean and 95 % band over seeds (paper Fig. 4)."""
    rewards = np.asarray(history["mean_reward"])
    figure_bands(path, runs, rewards, np.arange(1, rewards.shape[1] + 1), unit="s", xlabel="episode",
                 ylabel="average reward per step")


def figure_responses(path: Path, time, uncontrolled, controlled: dict, labels: dict = METHOD_NAMES) -> None:
    """Uncontrolled vs controlled roof displacement per method and delay (paper Fig. 5).

    ``controlled`` maps (method, delay) to a displacement history [m].
    """
    plt = _plt()
    keys = list(controlled)
    methods = list(dict.fromkeys(m for m, _ in keys))
    delays = list(dict.fromkeys(d for _, d in keys))
    fig, axes = plt.subplots(len(delays), len(methods), figsize=(5 * len(methods), 2.6 * len(delays)),
                             squeeze=False, sharex=True, sharey=True)
    for i, delay in enumerate(delays):
        for j, method in enumerate(methods):
            ax = axes[i][j]
            ax.plot(time, 100 * uncontrolled, color="0.6", lw=0.8, label="uncontrolled")
            if (method, delay) in controlled:
                ax.plot(time, 100 * controlled[(method, delay)], lw=0.8, label="controlled")
            ax.set_title(f"{labels.get(method, method)}, delay {delay:g} s", fontsize=9)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel("roof displacement [cm]")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def figure_filters(path: Path, filters: dict, control_dt: float | None) -> None:
    """The reward response filter (reflexive gamma weights) for each delay; ``control_dt`` [s] per
    step, or None to plot against env steps (a gymnax env)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 3.4))
    unit, scale = ("s", control_dt) if control_dt is not None else ("steps", 1.0)
    for delay, flt in filters.items():
        w = np.asarray(flt["weights"])
        ax.plot(np.arange(len(w)) * scale, w, label=f"delay {delay:g} {unit} (n = {len(w)}, sum = {w.sum():.0f})")
    ax.set_xlabel(f"time after the action [{unit}]")
    ax.set_ylabel("weight gamma_j")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(out_dir: Path, results: dict) -> dict:
    """Write a finished run folder's ``results.md`` (and ``paired.csv``), rendered from its results
    table (:func:`load_run`); returns the rows. A gymnax env's run: :func:`write_returns_report`."""
    out_dir = Path(out_dir)
    if results.get("kind") == "building":
        return write_building_report(out_dir, results)
    if results.get("kind", "structural") != "structural":
        return write_returns_report(out_dir, results)
    results = load_run(out_dir)  # the numbers from the run's results table
    rows = results_rows(results)
    paired = paired_rows(results)
    if paired:
        write_csv(out_dir / "paired.csv", paired)
    md = io.StringIO()
    md.write(f"# Results: {results['name']}\n\n")
    md.write(f"Structure `{results['structure']}`, training motion `{results['motion']}`, "
             f"{results['n_seeds']} seeds, {results['episodes']} episodes. Means over seeds with 95 % bootstrap "
             "intervals in brackets. Improvement = 100 (1 - controlled / uncontrolled) of the peak. "
             f"Acceleration is the {results['acceleration']} acceleration. "
             "'best of training' is the best greedy evaluation during training, selected on the peak displacement "
             f"of `{results['best_selected_on']}`; 'chance level' is the same selection over as many untrained "
             "networks. LQR rows use the known model (with a predictor through the delay line). On the peak "
             "displacement, the clairvoyant bound is the best force plan for the record known in advance (zero "
             "before the delay, within the force cap: a linear programme), which no causal controller can beat; "
             "the tuned LQR is a strong causal baseline (the LQR with the exact predictor, its force price tuned "
             "per delay on the training record, never below doing nothing there), not a bound. "
             f"'{LQR_TO_CLAIRVOYANT}' places each learner's improvement between the two: 0 = the tuned LQR, "
             "1 = the clairvoyant bound; above 0 is above the tuned LQR.\n")
    md.write(markdown_table(rows, method_labels(results.get("learner", "dqn"))))
    if paired:
        md.write("\n## Paired comparisons (final policy, peak displacement reduction, paired by seed)\n\n")
        for p in paired:
            md.write(f"- {p['record']}, delay {p['delay_s']:g} s: {p['summary']}\n")
    md.write(f"\nWall time {results['timings']['total_s']:.0f} s "
             f"(training {results['timings']['train_s']:.0f} s at {results['timings']['env_steps_per_s']:.0f} env-steps/s).\n")
    write_text_atomic(out_dir / "results.md", md.getvalue())
    return {"rows": rows, "paired": paired}


FIGURE_DATA = "figure_data.npz"  # written by jaxrl_delay.run.outputs


def write_figures(out_dir: Path, results: dict) -> None:
    """The training-reward, response and filter figures of a finished run folder, drawn from
    its ``results.json`` and ``figure_data.npz`` (no JAX needed); a building's peak drift profile
    (:func:`figure_drift_profile`) from its ``results.json`` alone."""
    out_dir = Path(out_dir)
    runs = results["runs"]
    if results.get("kind") == "building":  # drawn from results.json alone: a building writes no figure data
        figure_drift_profile(out_dir / FIG_DRIFT_PROFILE, results)
        return
    if results.get("kind", "structural") != "structural":
        with np.load(out_dir / FIGURE_DATA) as data:
            figure_learning_curves(out_dir / "fig_learning_curves.png", runs, data["eval_env_steps"],
                                   data["eval_return"], results["delay_unit"],
                                   method_labels(results.get("learner", "dqn")))
        if results["filters"]:
            figure_filters(out_dir / "fig_filters.png", {float(d): f for d, f in results["filters"].items()}, None)
        return
    with np.load(out_dir / FIGURE_DATA) as data:
        figure_training_reward(out_dir / "fig_training_reward.png", runs, {"mean_reward": data["mean_reward"]})
        disp = data["displacement"]
        # One seed per (method, delay): the median peak, so the figure is typical, not the best.
        controlled = {}
        for method in dict.fromkeys(r["method"] for r in runs):
            for delay in dict.fromkeys(r["delay_s"] for r in runs):
                idx = [i for i, r in enumerate(runs) if r["method"] == method and r["delay_s"] == delay]
                peaks = np.abs(disp[idx]).max(axis=1)
                controlled[(method, delay)] = disp[idx[int(np.argsort(peaks)[len(idx) // 2])]]
        figure_responses(out_dir / "fig_responses.png", data["time"], data["uncontrolled_displacement"], controlled,
                         method_labels(results.get("learner", "dqn")))
    if results["filters"]:
        figure_filters(out_dir / "fig_filters.png", {float(d): f for d, f in results["filters"].items()},
                       results["control_dt"])


# ----------------------------------------------------------------------------- a gymnax env's run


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
                    row[policy] = _interval(values)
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
            mine = dict(zip(at[at.method == method].seed, at[at.method == method].value))
            seeds = sorted(set(mine) & set(base))
            if len(seeds) < 2:
                continue
            comp = stats.paired_comparison([mine[s] for s in seeds], [base[s] for s in seeds])
            out.append({"delay": delay, "method": method, "baseline": baseline, "n": len(seeds),
                        "mean_difference": comp.mean_difference, "low": comp.interval.low, "high": comp.interval.high,
                        "p_sign_flip": comp.p_value, "summary": comp.summary(method, baseline, unit="")})
    return out


def _cell(interval, digits=1) -> str:
    return "" if interval is None else _fmt(interval.mean, interval.low, interval.high, digits)


def write_returns_report(out_dir: Path, results: dict) -> dict:
    """A gymnax env's ``results.md`` (and ``paired.csv``), rendered from its ``results.csv``."""
    from ..run.results_table import RESULTS_CSV, read

    out_dir = Path(out_dir)
    frame = read(out_dir / RESULTS_CSV)
    rows, paired = returns_summary(frame), returns_paired(frame)
    if paired:
        write_csv(out_dir / "paired.csv", paired)
    unit, labels = results["delay_unit"], method_labels(results.get("learner", "dqn"))
    lines = [f"# Results: {results['name']}", "",
             f"Env `{results['env']}` under action delays (in env {unit}), agent `{results['agent']}` observing "
             f"`{results['observe']}`, {results['n_seeds']} seeds, {results['env_steps']:,} env steps per run. "
             "Greedy returns: means over seeds with 95 % bootstrap intervals in brackets. 'final' is the policy at "
             "the end of training on the final evaluation episodes; 'best of training' is each seed's best greedy "
             "evaluation during training, selected and reported on the same episodes (in-sample); 'chance level' is "
             "the same selection over as many different untrained networks. Every run plays the same evaluation "
             "episodes (common random numbers).", ""]
    lines += table_lines([f"delay [{unit}]", "method", "final return", "best of training", "chance level"],
                         [[f"{r['delay']:g}", labels.get(r["method"], r["method"]), _cell(r.get("final")),
                           _cell(r.get("best")), _cell(r.get("chance"))] for r in rows])
    if paired:
        lines += ["## Paired comparisons (final return, paired by seed)", ""]
        lines += [f"- delay {p['delay']:g}: {p['summary']}" for p in paired] + [""]
    timings = results["timings"]
    lines.append(f"Wall time {timings['total_s']:.0f} s (training {timings['train_s']:.0f} s at "
                 f"{timings['env_steps_per_s']:.0f} env-steps/s).")
    write_text_atomic(out_dir / "results.md", "\n".join(lines) + "\n")
    return {"rows": rows, "paired": paired}


def figure_learning_curves(path: Path, runs: list[dict], env_steps, eval_return, unit: str,
                           labels: dict = METHOD_NAMES) -> None:
    """Greedy return at each evaluation point, mean and 95 % band over seeds, one panel per delay."""
    figure_bands(path, runs, eval_return, env_steps, unit=unit, xlabel="env steps", ylabel="greedy return",
                 width=4.2, labels=labels)


# ----------------------------------------------------------------------------- a building's run

BUILDING_BASELINES = {"lqg": "LQG on the env's sensors, designed for the delay",
                      "lqr_full_state": "full-state LQR, designed for the delay",
                      "lqr_hindsight": "LQR in hindsight: the full-state LQR chosen on each record in hindsight "
                                       "(an optimistic per-record selection, not a controller)"}
COUNT_CRITERIA = ("J15", "J16")


def criteria_lines(cells: dict, labels: list[str], names: list[str]) -> list[str]:
    """A J table laid out as the benchmark's: criteria as rows, one column per record x intensity
    (``cells[label][criterion]``) and the maximum over them."""
    def cell(name, value):
        return f"{int(round(value))}" if name in COUNT_CRITERIA else f"{value:#.3g}"

    lines = ["| criterion | " + " | ".join(labels) + " | max over records |", "|---|" + "---:|" * (len(labels) + 1)]
    for name in names:
        values = [cells[label][name] for label in labels]
        lines.append(f"| {name} | " + " | ".join(cell(name, v) for v in values) + f" | {cell(name, max(values))} |")
    return lines + [""]


def building_tables(frame, labels: list[str]) -> tuple[list[tuple[str, dict]], list[str]]:
    """``([(title, {label: {criterion: value}})], criteria names)`` from a building's held-out rows of results.csv: each
    learner's (method, delay) as its mean over seeds (its final policies, then, with abstention, the same
    abstaining with their validated margins, with their acting fraction), then each model-based row per delay."""
    held = frame[frame["protocol"] == "held_out"]
    names = list(dict.fromkeys(held.loc[held["policy"] == "final", "metric"]))
    tables = []

    def cells(rows, metrics=names):
        means = rows.groupby(["record", "metric"])["value"].mean()
        return {label: {name: float(means[(label, name)]) for name in metrics} for label in labels}

    learned = held[held["learner"] != ""]
    margins = frame[(frame["policy"] == "abstaining") & (frame["metric"] == "margin")]
    for (method, delay), rows in learned.groupby(["method", "delay"], sort=False):
        seeds = rows["seed"].nunique()
        title = f"{method}, delay {float(delay) * 1000:g} ms"
        tables.append((f"{title} (final policy, mean over {seeds} seeds)", cells(rows[rows["policy"] == "final"])))
        abstaining = rows[rows["policy"] == "abstaining"]
        if len(abstaining):
            chosen = margins[(margins["method"] == method) & (margins["delay"] == delay)]["value"]
            tables.append((f"{title} (abstaining with its validated margin, mean over {seeds} seeds; margins chosen: "
                           f"{', '.join(_margin_label(m) for m in chosen)})",
                           cells(abstaining, names + [m for m in ABSTAINING_ROWS if m in set(abstaining["metric"])])))
    for method, title in BUILDING_BASELINES.items():
        for delay, rows in held[held["method"] == method].groupby("delay", sort=False):
            tables.append((f"{title}, delay {float(delay) * 1000:g} ms", cells(rows)))
    return tables, names


ABSTAINING_ROWS = ("acting_fraction",)  # below an abstaining policy's J rows


def _margin_label(margin: float) -> str:
    return "never act" if math.isinf(margin) else f"{margin:g}"


def write_building_report(out_dir: Path, results: dict) -> dict:
    """A building's ``results.md``: the J criteria of the final policies (mean over seeds; with
    abstention, also of the abstaining ones) and of the LQG and full-state LQR baselines, per delay,
    rendered from its ``results.csv``."""
    from ..run.results_table import RESULTS_CSV, read

    out_dir = Path(out_dir)
    frame = read(out_dir / RESULTS_CSV)
    b, crit = results["building"], results["criteria"]
    labels = [c["label"] for c in crit["columns"]]
    tables, _ = building_tables(frame, labels)
    sensors = (f"accelerometers at floors {', '.join(map(str, b['accelerometer_floors']))}"
               if b["accelerometer_floors"] else "the full state")
    if b["drift_stories"]:
        sensors += f", drift sensors in stories {', '.join(map(str, b['drift_stories']))}"
    if b["observe_ground"]:
        sensors += ", the ground acceleration"
    beyond = {"pending": ", plus the commands in flight",
              "predicted": ", plus the state predicted through the delay from the LQG's Kalman estimate"}
    sensors += beyond.get(results["observe"], "")
    lines = [f"# Results: {results['name']}", "",
             f"Building `{b['name']}` ({b['n_floors']} floors, {b['n_devices']} devices, caps "
             f"{sorted(set(b['force_caps']))} N, weight {b['weight']:.4g} N); the learner ({results['learner']}, "
             f"agent `{results['agent']}`, observing `{results['observe']}`) sees {sensors} "
             f"(J16 = {b['n_sensors']}). Trained for {results['episodes']} episodes of {results['slot_steps']} "
             f"control steps of {results['control_dt']:g} s, each on a fresh synthetic motion; the benchmark "
             "records below are held out (never trained or selected on). Criteria of Ohtori et al. (2004) "
             "(`jaxrl_delay.physics.criteria`), each structural criterion normalised by this project's "
             "uncontrolled simulation of the same record and intensity (so the uncontrolled J1-J6 are 1). "
             "LQG and full-state LQR: `jaxrl_delay.baselines.lqg`, designed for each delay, noise-free; force "
             f"price r = {crit['baselines']['lqg_r_weight']:.4g}.", ""]
    calibration = next(iter(results["evaluations"].values()), {}).get("calibration")
    if calibration:
        times = calibration.get("validation_intensities", [1.0])
        draws = f"{calibration['validation_motions']} synthetic validation motions" + (
            "" if times == [1.0] else f" (each at {', '.join(f'{i:g}' for i in times)} times its intensity)")
    if calibration and results.get("residual_on"):
        base = str(results["residual_on"]).upper()
        lines += [f"Abstaining: each run's final policy corrects the {base} only where its critic's advantage over "
                  f"the zero correction is above margin x |Q(zero correction)|, elsewhere the {base} acts alone; the "
                  f"margin (or never correct) chosen per run on {draws} from the training distribution "
                  "(never a record below) by the mean of "
                  f"100 (1 - max(J1, J2)); never correcting is the {base} row. `acting_fraction`: the fraction of "
                  f"the record's control steps that correct the {base}.", ""]
    elif calibration:
        lines += ["Abstaining: each run's final policy commands zero force wherever its critic's advantage over "
                  "zero force is at most margin x |Q(zero force)|, the margin (or never act) chosen per run on "
                  f"{draws} from the training distribution "
                  "(never a record below) by the mean of 100 (1 - max(J1, J2)); never acting is the uncontrolled "
                  "building (J1-J6 = 1). `acting_fraction`: the fraction of the record's control steps that command "
                  "a force.", ""]
    for title, cells in tables:
        lines += [f"## {title}", "", *criteria_lines(cells, labels, list(next(iter(cells.values()))))]
    timings = results["timings"]
    lines.append(f"Wall time {timings['total_s']:.0f} s (training {timings['train_s']:.0f} s at "
                 f"{timings['env_steps_per_s']:.0f} env-steps/s).")
    write_text_atomic(out_dir / "results.md", "\n".join(lines) + "\n")
    return {"tables": tables}


DRIFT_PROFILE = "drift_profile"  # the criteria block's key (jaxrl_delay.run.building_experiment.DRIFT_PROFILE)
FIG_DRIFT_PROFILE = "fig_drift_profile.png"


def drift_profile_column(profiles: dict) -> int:
    """The column (record x intensity) where the uncontrolled building's peak drift ratio, the
    maximum over its stories, is largest: the strongest shaking the building is scored on."""
    return int(np.argmax([max(profile) for profile in profiles["uncontrolled"]]))


def figure_drift_profile(path: Path, results: dict) -> bool:
    """A building's peak interstory drift ratio of each story (``max_t |u_i - u_{i-1}| / h_i``, in
    percent) over the height, one panel per delay: the uncontrolled building, the LQG and the
    full-state LQR designed for that delay, and each method's final policies (the mean over seeds,
    with the min-max over seeds as a band).

    All lines are on one column (record x intensity), the one where the uncontrolled peak drift
    ratio is largest (:func:`drift_profile_column`, named in the title), so every profile is one
    response that happened, not an envelope mixing records.

    Reads ``results["criteria"]["drift_profile"]`` (and the baselines' ``drift_profile``) only.
    Returns False, drawing nothing, for a results dict without drift profiles (a folder written
    before them); a missing baseline is left out of the panels.
    """
    crit = results.get("criteria") or {}
    profiles = crit.get(DRIFT_PROFILE)
    if not profiles or not profiles.get("uncontrolled"):
        return False
    column = drift_profile_column(profiles)
    baselines = (crit.get("baselines") or {}).get(DRIFT_PROFILE, {})
    runs = results["runs"]
    labels = method_labels(results.get("learner", "dqn"))
    methods = list(dict.fromkeys(r["method"] for r in runs))
    delays = list(dict.fromkeys(float(_run_delay(r)) for r in runs))
    corrects = " correcting the LQG" if results.get("residual_on") else ""  # agent.residual_on=lqg
    uncontrolled = 100 * np.asarray(profiles["uncontrolled"][column])
    stories = np.arange(1, len(uncontrolled) + 1)

    plt = _plt()
    height = 2.8 + 0.22 * len(stories)  # [in]; the legend sits below the panels, so it hides no line
    fig, axes = plt.subplots(1, len(delays), figsize=(max(6.5, 3.6 * len(delays)), height),
                             squeeze=False, sharex=True, sharey=True)
    for ax, delay in zip(axes[0], delays):
        # On top, dashed: a controller that barely acts lies on it and must not hide it.
        ax.plot(uncontrolled, stories, color="0.35", ls="--", marker="o", ms=3, zorder=4, label="uncontrolled")
        for key, label, color, marker in (("lqg", "LQG", "tab:green", "s"),
                                          ("lqr_full_state", "full-state LQR", "tab:purple", "^"),
                                          ("lqr_hindsight", "LQR in hindsight (per-record selection)", "tab:olive", "x")):
            rows = baselines.get(key, {}).get(str(delay))
            if rows:
                ax.plot(100 * np.asarray(rows[column]), stories, color=color, marker=marker, ms=3, label=label)
        for method in methods:
            idx = [i for i, r in enumerate(runs) if r["method"] == method and float(_run_delay(r)) == delay]
            seeds = 100 * np.asarray([profiles["final"][i][column] for i in idx])  # (seeds, stories)
            line, = ax.plot(seeds.mean(axis=0), stories, marker="o", ms=3,
                            label=f"{labels.get(method, method)}{corrects} (mean, min-max of {len(idx)} seeds)")
            ax.fill_betweenx(stories, seeds.min(axis=0), seeds.max(axis=0), color=line.get_color(), alpha=0.2)
        ax.set_title(f"delay {delay * 1000:g} ms", fontsize=9)
        ax.set_xlabel("peak interstory drift ratio [%]")
        ax.set_xlim(left=0)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("story")
    axes[0][0].set_yticks(stories if len(stories) <= 20 else stories[::2])
    handles, names = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=min(len(names), 3), fontsize=7, frameon=False)
    name = (results.get("building") or {}).get("name", "building")
    fig.suptitle(f"{name}: peak drift profile on {crit['columns'][column]['label']} "
                 "(the column with the largest uncontrolled peak drift)", fontsize=9)
    legend_rows = -(-len(names) // 3)
    fig.tight_layout(rect=(0, (0.15 + 0.17 * legend_rows) / height, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True
