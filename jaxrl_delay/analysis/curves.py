"""Improvement against delay, shared by the delay-curve reports: each seed's peak-displacement
improvement per delay (in-sample on the training record, held out the mean over the held-out
records), the references per delay, where a learner stops helping, and the figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import stats
from . import frame as F
from .labels import REFERENCES, short
from .tables import table_lines

DISPLACEMENT = "peak_displacement"


def interval(values) -> stats.Interval:
    """The mean over seeds and its 95 % bootstrap interval (seed 0), as every report gives it."""
    return stats.bootstrap_ci(np.asarray(list(values), dtype=np.float64), seed=0)


def training_record(rows) -> str:
    """A job's training record: its first evaluation set."""
    return rows.record.iloc[0]


def held_out(rows) -> bool:
    return bool((rows.protocol == "held_out").any())


def seeds(rows, method: str, delay: float, policy: str = "final", scope: str = "training") -> dict[int, float]:
    """Seed -> improvement [%] of a job's ``method`` at ``delay``: on its training record
    (``scope="training"``) or the mean over its held-out records (``"held_out"``)."""
    where = dict(method=method, delay=delay, policy=policy, metric=DISPLACEMENT)
    if scope == "training":
        return F.by_seed(F.select(rows, record=training_record(rows), **where))
    return F.by_seed(F.select(rows, protocol="held_out", **where))


def references(rows, scope: str = "training") -> dict[str, dict[float, float]]:
    """``{reference: {delay: improvement %}}`` of the tuned LQRs and the clairvoyant bound a job wrote
    (held out: the mean over the held-out records)."""
    mine = F.select(rows, record=training_record(rows)) if scope == "training" else F.select(rows, protocol="held_out")
    out: dict[str, dict[float, float]] = {}
    for name in ("lqr_tuned", "lqr_tuned_continuous", "clairvoyant"):
        for delay in F.delays(rows):
            values = F.select(mine, method=name, delay=delay, metric=DISPLACEMENT).improvement.to_numpy()
            if len(values):
                out.setdefault(name, {})[delay] = float(values[0] if len(values) == 1 else np.mean(values))
    return out


def mean(points: dict, delay: float) -> float:
    values = list(points.get(delay, {}).values())
    return float(np.mean(values)) if values else float("nan")


def delay_marks(delays, means) -> tuple[float | None, float | None]:
    """(the largest delay up to which the improvement keeps at least half of its delay-0 value,
    the smallest delay at which it falls below 0); None where there is no such delay."""
    order = np.argsort(delays)
    delays, means = np.asarray(delays, dtype=float)[order], np.asarray(means, dtype=float)[order]
    half = None
    if delays[0] == 0.0 and means[0] > 0:
        for d, m in zip(delays, means):
            if m < 0.5 * means[0]:
                break
            half = float(d)
    below = next((float(d) for d, m in zip(delays, means) if m < 0), None)
    return half, below


def marks_lines(curves: list[tuple[str, str, dict]]) -> list[str]:
    """Where each learner stops helping: ``curves`` are (protocol, label, {delay: {seed: value}})."""
    rows = []
    for protocol, label, points in curves:
        delays = sorted(d for d in points if points[d])
        half, below = delay_marks(delays, [mean(points, d) for d in delays])
        rows.append([protocol.replace("_", "-"), label, f"{mean(points, 0.0):.1f}",
                     "—" if half is None else f"{half:g}", "—" if below is None else f"{below:g}"])
    return table_lines(["protocol", "learner", "improvement at 0 s %", "largest delay keeping ≥ half of it [s]",
                        "smallest delay below 0 [s]"], rows)


REFERENCE_STYLES = {"clairvoyant": dict(color="k", lw=2), "lqr_tuned": dict(color="k", lw=2, ls="-."),
                    "lqr_tuned_continuous": dict(color="k", lw=1.2, ls=":")}


def delay_axes(ax, ylabel: str) -> None:
    """Improvement against delay: a symlog delay axis that still shows 0, the zero line, and the
    improvement cut at -150 % (harm beyond that is off the chart, not off the table)."""
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xscale("symlog", linthresh=0.01)
    ax.set_xlim(left=0.0)
    ax.set_ylim(bottom=max(-150.0, ax.get_ylim()[0]), top=105)
    ax.set_xlabel("delay [s] (symlog)")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)


def figure(path: Path, panels: dict[str, dict], ylabel: str = "peak displacement improvement [%]",
           extra=None) -> None:
    """One panel per title: ``{title: {"lines": [(label, {delay: {seed: v}}, style, band)],
    "references": {name: {delay: v}}}}``, each line its mean over seeds (with its 95 % band)."""
    from .tables import plt

    pyplot = plt()
    fig, axes = pyplot.subplots(1, len(panels), figsize=(6.5 * len(panels), 4.6), squeeze=False)
    for ax, (title, panel) in zip(axes[0], panels.items()):
        for label, points, style, band in panel["lines"]:
            delays = sorted(d for d in points if points[d])
            ivs = [interval(points[d].values()) for d in delays]
            ax.plot(delays, [iv.mean for iv in ivs], marker="o", ms=3, label=label, **style)
            if band:
                ax.fill_between(delays, [iv.low for iv in ivs], [iv.high for iv in ivs], color=style.get("color"),
                                alpha=0.15)
        for name, values in panel.get("references", {}).items():
            ds = sorted(values)
            ax.plot(ds, [values[d] for d in ds], label=short(REFERENCES[name]), **REFERENCE_STYLES[name])
        if extra:
            extra(ax)
        delay_axes(ax, ylabel)
        ax.set_title(title)
        ax.legend(fontsize=6, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    pyplot.close(fig)
