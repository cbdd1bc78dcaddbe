"""The runner's data files beside ``results.json``: learning curves and the arrays figures need.

``learning_curves.csv``: one row per (run, slot) with every logged training metric.
``figure_data.npz``: per-slot training reward of every run; for the structural env, the monitored
floor's displacement [m] at every control step under each run's final greedy policy on the
training record, beside the uncontrolled one; for a gymnax env, every run's greedy return at each
evaluation point. :func:`jaxrl_delay.analysis.report.write_figures` draws from these files only,
so figures can be redrawn without JAX.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

from ..files import temporary_path, write_text_atomic
from . import evaluate

LEARNING_CURVES = "learning_curves.csv"
FIGURE_DATA = "figure_data.npz"


def write_learning_curves(path: Path, runs: list[dict], history: dict) -> None:
    """One row per (run, slot) with every logged metric (the slot column is ``episode``: a structural
    episode, or a gymnax env's segment)."""
    names = sorted(history)
    n_episodes = np.asarray(history[names[0]]).shape[1]
    out = io.StringIO()
    w = csv.writer(out)
    w.writerow(["run", "method", "delay", "delay_unit", "seed", "episode", *names])
    for i, r in enumerate(runs):
        for e in range(n_episodes):
            w.writerow([i, r["method"], r["delay"], r["delay_unit"], r["seed"], e,
                        *(f"{float(history[k][i, e]):.6g}" for k in names)])
    write_text_atomic(path, out.getvalue())


def write_figure_data(path: Path, prep, training) -> None:
    exp, n = prep.exp, prep.n_runs
    if exp.kind != "structural":
        _save_npz(path, mean_reward=np.asarray(training.history["mean_reward"]),
                  eval_return=np.asarray(training.history["eval_return"]),
                  eval_env_steps=np.asarray(training.history["eval_episode"]) * exp.slot_steps)
        return
    hist = prep.histories_fn(training.state.learner.params, prep.run_params.env)
    monitored = exp.structure.monitored
    uncontrolled = evaluate.uncontrolled_history(exp.env, next(iter(exp.env_params.values())))
    _save_npz(path, mean_reward=np.asarray(training.history["mean_reward"]),
              displacement=np.asarray(hist["displacement"])[:n, :, monitored],
              uncontrolled_displacement=uncontrolled["displacement"][:, monitored],
              time=np.arange(1, exp.env.episode_steps + 1) * exp.env_config.control_dt)


def _save_npz(path: Path, **arrays) -> None:
    tmp = temporary_path(path)
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    os.replace(tmp, path)
