"""The runner's data files beside ``results.json``: learning curves and the arrays figures need.

``learning_curves.csv``: one row per (run, slot) with every logged training metric.
``figure_data.npz``: the arrays the experiment's figures need (per-slot training reward of every
run and, by family, the monitored floor's displacement history or the greedy return at each
evaluation point: :meth:`jaxrl_delay.run.contract.Experiment.figure_data`).
:func:`jaxrl_delay.analysis.report.write_figures` draws from these files only, so figures can be
redrawn without JAX.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

from ..files import temporary_path, write_text_atomic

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


def write_figure_data(path: Path, arrays: dict) -> None:
    """``arrays`` (the experiment's :meth:`~jaxrl_delay.run.contract.Experiment.figure_data`) as one
    compressed ``.npz``, written atomically."""
    tmp = temporary_path(path)
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    os.replace(tmp, path)
