"""Paired tests of one run's (or two runs') learners by seed, on the improvement of the long table
(:func:`jaxrl_delay.analysis.frame.load`): each method against a baseline, best of training against
the chance level, one job against another (an ablation against the default)."""

from __future__ import annotations

import numpy as np

from .. import stats
from . import frame as F


def seed_reductions(rows, record: str, method: str, delay: float, metric: str = "peak_displacement",
                    policy: str = "final") -> dict[int, float]:
    """Each seed's improvement [%] of ``method`` at ``delay`` on ``record`` (``policy``: ``final``,
    ``abstaining``, ``best`` or ``chance``)."""
    return F.by_seed(F.select(rows, record=record, method=method, delay=delay, policy=policy, metric=metric))


def compare(a: dict, b: dict, min_seeds: int = 1) -> dict | None:
    """``a`` against ``b`` (seed -> value) on their common seeds: their means (``mean_a``,
    ``mean_b``), the difference a - b with its 95 % interval (``mean_difference``, ``low``,
    ``high``), the sign-flip and Wilcoxon p-values, ``n``, ``significant``, ``direction``, and the
    :class:`jaxrl_delay.stats.PairedComparison` itself (``comparison``); None below ``min_seeds``."""
    seeds = sorted(set(a) & set(b))
    if len(seeds) < max(min_seeds, 1):
        return None
    comp = stats.paired_comparison([a[s] for s in seeds], [b[s] for s in seeds])
    return dict(mean_a=float(np.mean([a[s] for s in seeds])), mean_b=float(np.mean([b[s] for s in seeds])),
                mean_difference=comp.mean_difference, low=comp.interval.low, high=comp.interval.high,
                p_sign_flip=comp.p_value, p_wilcoxon=comp.wilcoxon_p, n=comp.n, significant=comp.significant,
                direction=comp.direction, comparison=comp)


def paired_row(record, protocol, delay, method, baseline, metric, a: dict, b: dict) -> dict | None:
    """``a`` against ``b`` (:func:`compare`) as a row naming what is compared; None without a common seed."""
    row = compare(a, b)
    if row is None:
        return None
    comp = row.pop("comparison")
    return dict(record=record, protocol=protocol, delay_s=delay, method=method, baseline=baseline, metric=metric,
                mean_a=row.pop("mean_a"), mean_b=row.pop("mean_b"), summary=comp.summary(method, baseline, unit="pp"),
                **row)


def records(rows):
    learned = rows[rows.learner != ""]
    return [(r, learned.protocol[learned.record == r].iloc[0]) for r in dict.fromkeys(learned.record)]


def paired_rows(rows, baseline: str = "one_step", metric: str = "peak_displacement") -> list[dict]:
    """Each method against ``baseline``, paired by seed, on the final policy's improvement."""
    methods = F.methods(rows)
    if baseline not in methods:
        return []
    return [p for record, protocol in records(rows) for delay in F.delays(rows[rows.learner != ""])
            for method in methods if method != baseline
            if (p := paired_row(record, protocol, delay, method, baseline, metric,
                                seed_reductions(rows, record, method, delay, metric),
                                seed_reductions(rows, record, baseline, delay, metric)))]


def best_vs_chance_rows(rows, metric: str = "peak_displacement") -> list[dict]:
    """Best of training against the chance level, paired by seed: is a best-of number more than luck?"""
    return [p for record, protocol in records(rows) for delay in F.delays(rows[rows.learner != ""])
            for method in F.methods(rows)
            if (p := paired_row(record, protocol, delay, f"{method} best of training", "chance level", metric,
                                seed_reductions(rows, record, method, delay, metric, "best"),
                                seed_reductions(rows, record, method, delay, metric, "chance")))]


def paired_across(rows, reference, name: str, reference_name: str, reference_method: str | None = None,
                  metric: str = "peak_displacement") -> list[dict]:
    """One job's runs against another's (an ablation against the default), paired by seed: every
    (record, delay, method) of ``rows`` that ``reference`` also has, against its ``reference_method``
    (the same method if None). Seeds share their random streams across jobs (``train.run_key``)."""
    return [p for record, protocol in records(rows) if record in set(reference.record)
            for delay in F.delays(rows[rows.learner != ""]) for method in F.methods(rows)
            if (p := paired_row(record, protocol, delay, f"{method} ({name})",
                                f"{reference_method or method} ({reference_name})", metric,
                                seed_reductions(rows, record, method, delay, metric),
                                seed_reductions(reference, record, reference_method or method, delay, metric)))]
