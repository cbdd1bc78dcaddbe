"""A finished run folder's tables and figures, from its results. Reads results; never reaches into training.

:func:`write_report` writes ``results.md``: a structure's in the paper's layout
(:mod:`.structural_run`), a building's J criteria (:mod:`.building_run`), a gymnax env's returns
(:mod:`.returns_run`). :func:`write_figures` draws the run's figures (:mod:`.figures`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .building_run import write_building_report
from .figures import (FIG_DRIFT_PROFILE, drift_profile_column, figure_drift_profile, figure_filters,  # noqa: F401
                      figure_learning_curves, figure_responses, figure_training_reward)
from .returns_run import write_returns_report
from .structural_run import write_structural_report


def write_report(out_dir: Path, results: dict) -> dict:
    """Write a finished run folder's ``results.md`` (and ``paired.csv``), rendered from its results
    table; returns the rows."""
    if "criteria" in results:  # a building's held-out criteria
        return write_building_report(Path(out_dir), results)
    if results.get("delay_unit", "s") != "s":  # a gymnax env: returns, delays in steps
        return write_returns_report(Path(out_dir), results)
    return write_structural_report(Path(out_dir), results)


FIGURE_DATA = "figure_data.npz"  # written by jaxrl_delay.run.outputs


def write_figures(out_dir: Path, results: dict) -> None:
    """The figures of a finished run folder, drawn from its ``results.json`` and ``figure_data.npz``:
    training reward, responses and filters (a structure), learning curves (a gymnax env), the peak
    drift profile (a building, from results.json alone)."""
    out_dir, runs, learner = Path(out_dir), results["runs"], results.get("learner", "dqn")
    if "criteria" in results:
        figure_drift_profile(out_dir / FIG_DRIFT_PROFILE, results)
        return
    filters = {float(d): f for d, f in results["filters"].items()}
    with np.load(out_dir / FIGURE_DATA) as data:
        if results.get("delay_unit", "s") != "s":
            figure_learning_curves(out_dir / "fig_learning_curves.png", runs, data["eval_env_steps"],
                                   data["eval_return"], results["delay_unit"], learner)
            if filters:
                figure_filters(out_dir / "fig_filters.png", filters, None)
            return
        figure_training_reward(out_dir / "fig_training_reward.png", runs, {"mean_reward": data["mean_reward"]})
        disp, controlled = data["displacement"], {}
        for method in dict.fromkeys(r["method"] for r in runs):  # the median seed: typical, not the best
            for delay in dict.fromkeys(r["delay_s"] for r in runs):
                idx = [i for i, r in enumerate(runs) if r["method"] == method and r["delay_s"] == delay]
                controlled[(method, delay)] = disp[idx[int(np.argsort(np.abs(disp[idx]).max(axis=1))[len(idx) // 2])]]
        figure_responses(out_dir / "fig_responses.png", data["time"], data["uncontrolled_displacement"], controlled,
                         learner)
    if filters:
        figure_filters(out_dir / "fig_filters.png", filters, results["control_dt"])
