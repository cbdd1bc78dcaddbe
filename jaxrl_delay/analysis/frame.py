"""The one loader: the results tables of many run folders as one long pandas DataFrame.

Every report reads its numbers from :func:`load`: one row per job x run x evaluation set x policy
x metric (the columns of ``results.csv``, :mod:`jaxrl_delay.run.results_table`), a ``job``
column naming the run folder, and the ``improvement`` computed here and nowhere else.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd

from ..run.results_table import RESULTS_CSV, csv_text, is_table, load_results, read, rows

FIGURE_DATA = "figure_data.npz"  # a run's curves (jaxrl_delay.run.outputs)

PEAKS = {"displacement": "peak_displacement", "velocity": "peak_velocity"}


def improvement(value, uncontrolled):
    """100 (1 - controlled / uncontrolled) [%]: the share of the uncontrolled peak a controller removes."""
    with np.errstate(divide="ignore", invalid="ignore"):  # a row without an uncontrolled peak: NaN or inf
        return 100 * (1 - value / uncontrolled)


def _table(folder: Path) -> pd.DataFrame:
    """One run folder's results table; a folder written before results.csv, from its results.json."""
    path = folder / RESULTS_CSV
    if path.exists() and is_table(path):
        return read(path)
    return read(io.StringIO(csv_text(rows(load_results(folder)))))  # the table it would have written


def with_improvement(table: pd.DataFrame) -> pd.DataFrame:
    """``table`` with an ``improvement`` column: each row against the uncontrolled row of its record,
    delay and metric (a bound's peak displacement against the uncontrolled peak it was solved for,
    its ``uncontrolled_peak_displacement`` row); NaN where there is none."""
    keys = ["job", "record", "delay", "metric"]
    base = table[table.method == "uncontrolled"].drop_duplicates(keys).set_index(keys)["value"]
    own = table[table.metric == "uncontrolled_peak_displacement"].drop_duplicates(["job", "method", "record", "delay"])
    own = own.assign(metric="peak_displacement").set_index(["job", "method", "record", "delay", "metric"])["value"]
    index = pd.MultiIndex.from_frame(table[keys])
    u = base.reindex(index).to_numpy()
    mine = own.reindex(pd.MultiIndex.from_frame(table[["job", "method", "record", "delay", "metric"]])).to_numpy()
    u = np.where(np.isnan(mine), u, mine)
    return table.assign(improvement=improvement(table["value"].to_numpy(dtype=np.float64), u))


def load(folders: dict[str, Path]) -> pd.DataFrame:
    """``{job: run folder}`` as one long table (jobs in the order given; a folder without results is
    left out)."""
    tables = [_table(Path(f)).assign(job=job) for job, f in folders.items() if (Path(f) / "results.json").exists()]
    if not tables:
        return pd.DataFrame(columns=["job", "method", "delay", "seed", "record", "protocol", "policy", "metric",
                                     "value", "improvement", "learner", "observe"])
    return with_improvement(pd.concat(tables, ignore_index=True))


def below(folder: Path) -> dict[str, Path]:
    """Every finished run folder below ``folder`` (one with a results.csv), by its path from ``folder``."""
    return {p.parent.relative_to(folder).as_posix(): p.parent for p in sorted(Path(folder).rglob(RESULTS_CSV))}


def learning_curves(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    """A run folder's evaluation points [env steps] and each run's greedy return there (runs, points)."""
    with np.load(Path(folder) / FIGURE_DATA) as data:
        return data["eval_env_steps"], data["eval_return"]


def summaries(folders: dict[str, Path]) -> dict[str, dict]:
    """Each finished job's ``results.json`` (its settings, timings and figure data), by job."""
    return {job: load_results(f) for job, f in folders.items() if (Path(f) / "results.json").exists()}


def select(frame: pd.DataFrame, **where) -> pd.DataFrame:
    """The rows whose columns equal ``where`` (a delay compares as a float)."""
    mask = np.ones(len(frame), dtype=bool)
    for column, value in where.items():
        mask &= (frame[column].astype(float) == float(value)).to_numpy() if column == "delay" \
            else (frame[column] == value).to_numpy()
    return frame[mask]


def by_seed(frame: pd.DataFrame, column: str = "improvement") -> dict[int, float]:
    """Seed -> ``column``, the mean over the records where a seed has several (in record order)."""
    if frame.empty:
        return {}
    records = list(dict.fromkeys(frame.record))
    if len(records) == 1:
        return {int(s): float(v) for s, v in zip(frame.seed, frame[column])}
    per = [dict(zip(frame.seed[frame.record == r], frame[column][frame.record == r])) for r in records]
    return {int(s): float(np.mean([d[s] for d in per])) for s in per[0]}


def delays(frame: pd.DataFrame) -> list[float]:
    return [float(d) for d in dict.fromkeys(frame.delay)]


def methods(frame: pd.DataFrame) -> list[str]:
    return list(dict.fromkeys(frame.method[frame.learner != ""]))
