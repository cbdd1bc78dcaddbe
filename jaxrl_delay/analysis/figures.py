"""The figures of one run folder, drawn from its results.json and figure_data.npz (no jax)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .labels import label
from .tables import plt as _plt


def _run_delay(run: dict):
    return run["delay"] if "delay" in run else run["delay_s"]  # archived runs name it delay_s


def figure_bands(path: Path, runs: list[dict], values, x, *, unit: str, xlabel: str, ylabel: str,
                 width: float = 4.5, learner: str = "dqn") -> None:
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
            ax.plot(x, mean, label=label(method, learner))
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


def figure_responses(path: Path, time, uncontrolled, controlled: dict, learner: str = "dqn") -> None:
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
            ax.set_title(f"{label(method, learner)}, delay {delay:g} s", fontsize=9)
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


LEARNER_COLORS = {"one_step": "tab:blue", "n_step": "tab:purple", "delay_shifted": "tab:red", "filtered": "tab:orange",
                  "delay_aware": "tab:green", "delay_aware_wide": "tab:olive", "sac": "tab:blue",
                  "sac_augmented": "tab:green", "bpql": "tab:red", "td3": "tab:purple",
                  "td3_augmented": "tab:olive"}  # one colour per learner in every panel


def figure_return_grid(path: Path, curves: dict[str, dict]) -> None:
    """Greedy return against env steps, mean over seeds (band: one standard error), one panel per
    (env, delay): ``curves`` is ``{env: {(learner, delay, seed): (env steps, returns)}}``, a learner
    a DQN target or an agent (``delay_aware``, ``sac``, ...)."""
    plt = _plt()
    envs = list(curves)
    delays = sorted({d for c in curves.values() for _, d, _ in c})
    fig, axes = plt.subplots(len(envs), len(delays), figsize=(3.2 * len(delays), 2.6 * len(envs)), squeeze=False,
                             sharex=True)
    for i, env in enumerate(envs):
        for j, delay in enumerate(delays):
            ax = axes[i][j]
            for learner in dict.fromkeys(k[0] for k in curves[env]):
                runs = [v for (lab, d, _), v in curves[env].items() if lab == learner and d == delay]
                if not runs:
                    continue
                steps = np.asarray(runs[0][0]) / 1000
                values = np.array([r[1] for r in runs])
                mean = values.mean(0)
                err = values.std(0, ddof=1) / np.sqrt(len(values)) if len(values) > 1 else 0
                color = LEARNER_COLORS.get(learner)
                ax.plot(steps, mean, label=label(learner, agent=learner), color=color)
                ax.fill_between(steps, mean - err, mean + err, alpha=0.2, color=color)
            ax.set_title(f"{env}, delay {delay:g}", fontsize=9)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel("greedy return")
                ax.legend(fontsize=6)  # each env's own learners
            if i == len(envs) - 1:
                ax.set_xlabel("env steps (thousands)")
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def figure_learning_curves(path: Path, runs: list[dict], env_steps, eval_return, unit: str,
                           learner: str = "dqn") -> None:
    """Greedy return at each evaluation point, mean and 95 % band over seeds, one panel per delay."""
    figure_bands(path, runs, eval_return, env_steps, unit=unit, xlabel="env steps", ylabel="greedy return",
                 width=4.2, learner=learner)


DRIFT_PROFILE = "drift_profile"  # the criteria block's key (jaxrl_delay.run.benchmark_criteria.DRIFT_PROFILE)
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
    learner = results.get("learner", "dqn")
    methods = list(dict.fromkeys(r["method"] for r in runs))
    delays = list(dict.fromkeys(float(_run_delay(r)) for r in runs))
    corrects = f" correcting the {str(results['residual_base']).upper()}" if results.get("residual_base") else ""
    uncontrolled = 100 * np.asarray(profiles["uncontrolled"][column])
    stories = np.arange(1, len(uncontrolled) + 1)

    plt = _plt()
    height = 2.8 + 0.22 * len(stories)  # [in]; the legend sits below the panels, so it hides no line
    fig, axes = plt.subplots(1, len(delays), figsize=(max(6.5, 3.6 * len(delays)), height),
                             squeeze=False, sharex=True, sharey=True)
    for ax, delay in zip(axes[0], delays):
        # On top, dashed: a controller that barely acts lies on it and must not hide it.
        ax.plot(uncontrolled, stories, color="0.35", ls="--", marker="o", ms=3, zorder=4, label="uncontrolled")
        for key, name, color, marker in (("lqg", "LQG", "tab:green", "s"),
                                          ("lqr_full_state", "full-state LQR", "tab:purple", "^"),
                                          ("lqr_hindsight", "LQR in hindsight (per-record selection)", "tab:olive",
                                           "x")):
            rows = baselines.get(key, {}).get(str(delay))
            if rows:
                ax.plot(100 * np.asarray(rows[column]), stories, color=color, marker=marker, ms=3, label=name)
        for method in methods:
            idx = [i for i, r in enumerate(runs) if r["method"] == method and float(_run_delay(r)) == delay]
            seeds = 100 * np.asarray([profiles["final"][i][column] for i in idx])  # (seeds, stories)
            line, = ax.plot(seeds.mean(axis=0), stories, marker="o", ms=3,
                            label=f"{label(method, learner)}{corrects} (mean, min-max of {len(idx)} seeds)")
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
