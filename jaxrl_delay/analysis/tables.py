"""Markdown tables, CSV files, Holm's correction and the figure backend every report uses."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from .. import stats
from ..files import write_text_atomic


def table_lines(header: list[str], rows) -> list[str]:
    """A Markdown table (header, rule, one line per row of cells) and a blank line, as lines."""
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(str(c) for c in row) + " |" for row in rows), ""]


def cell(iv: stats.Interval | None, digits: int = 1) -> str:
    """An interval's table cell (:meth:`jaxrl_delay.stats.Interval.format`); empty where there is none."""
    return "" if iv is None else iv.format(digits)


def interval(mean, low, high, n: int = 2) -> stats.Interval:
    """A mean and its interval, as a row of a table holds them."""
    return stats.Interval(mean, low, high, n, 0.95)


def difference(row: dict, digits: int = 1) -> str:
    """A paired row's difference and its interval, signed (``+12.3 [4.1, 20.0]``)."""
    return interval(row["mean_difference"], row["low"], row["high"]).format(digits, signed=True)


def write_csv(path: Path, rows: list[dict]) -> None:
    """``rows`` as a CSV file, one column per key any row has."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=keys)
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(path, buf.getvalue())


def csv_text(header: list[str], rows, lineterminator: str = "\r\n") -> str:
    """A CSV file's text: ``header``, then one line per row of cells."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator=lineterminator)
    writer.writerow(header)
    writer.writerows(rows)
    return buf.getvalue()


def holm_by(rows: list[dict], family) -> list[bool]:
    """Holm's correction of the sign-flip p-values within each family (``family(row)`` names it)."""
    reject = [False] * len(rows)
    for fam in dict.fromkeys(family(p) for p in rows):
        idx = [i for i, p in enumerate(rows) if family(p) == fam]
        for i, rej in zip(idx, stats.holm_bonferroni([rows[i]["p_sign_flip"] for i in idx])):
            reject[i] = bool(rej)
    return reject


def jobs_table(runs: dict[str, dict], labels: dict | None = None) -> list[str]:
    """Each finished job: its runs, episodes, wall time and speed (and its learner, given ``labels``)."""
    head = ["job", *(["learner"] if labels else []), "runs", "episodes", "wall time [min]", "env-steps/s"]
    return table_lines(head, [[n, *([labels[n]] if labels else []), str(len(r["runs"])), str(r["episodes"]),
                               f"{r['timings']['total_s'] / 60:.1f}", f"{r['timings']['env_steps_per_s']:,.0f}"]
                              for n, r in runs.items()])


def plt():
    """matplotlib's pyplot on the file-only backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot

    return pyplot
