"""Small-sample statistics for comparing RL methods over seeds.

Everything here is numpy + scipy (no jax) and deterministic given ``seed``.

Conventions
-----------
* An :class:`Interval` is a point estimate (the sample mean) with a two-sided
  bootstrap confidence interval over the *units being resampled* (seeds, or
  untrained networks for a chance level).
* :func:`paired_comparison` treats ``a[i]`` and ``b[i]`` as the same seed (and
  the same evaluation record), and works on the differences ``d = a - b``.
  Its p-value is a sign-flip permutation test of the mean difference (the
  null hypothesis is that each ``d[i]`` is symmetric about 0), exact over all
  ``2**n`` sign flips for ``n <= 12``; the Wilcoxon signed-rank p-value is
  reported beside it as a rank-based check.
* :func:`best_of` is the single place where "best checkpoint" selection
  happens.  :func:`best_of_selected` and :func:`chance_level` call it (through
  the module attribute, so a monkeypatched spy sees the calls), which
  guarantees that "best of training" and its chance level are computed by the
  same selection code.

Resampling is scipy's
---------------------
The bootstrap is :func:`scipy.stats.bootstrap` and the sign-flip test is
:func:`scipy.stats.permutation_test`; this module only validates inputs, fixes
the random generator (``numpy.random.default_rng(seed)``, so the same input
and seed give the same numbers), handles the cases scipy rejects or warns on
(one value, all values equal, a degenerate BCa interval) and packages the
results.  Nothing here imports jax or the rest of the package.

``method="percentile"`` (the default)
    The interval is the ``(1-c)/2`` and ``(1+c)/2`` quantiles of the bootstrap
    distribution of the mean.  At small n it under-covers somewhat (for normal
    data its coverage is roughly that of a z-interval with the plug-in
    variance: ~90 % nominal-95 % at n=10, ~93 % at n=20).

``method="bca"``
    Bias-corrected and accelerated (Efron 1987), scipy's ``method="BCa"``:
    bias correction from the fraction of bootstrap means below the sample
    mean, acceleration from the jackknife.  Where scipy cannot form it (the
    bias correction is infinite because every bootstrap mean lies on one side
    of the sample mean, which needs a tiny ``n_resamples``), the percentile
    interval of the same bootstrap distribution is returned instead.

When all values are equal the bootstrap distribution is degenerate and both
methods return ``low == high == mean`` without calling scipy.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import scipy.stats

__all__ = [
    "Interval",
    "PairedComparison",
    "bootstrap_ci",
    "paired_comparison",
    "best_of",
    "best_of_selected",
    "chance_level",
    "holm_bonferroni",
]

#: Largest n for which the sign-flip test always enumerates all 2**n flips
#: (4096 at n = 12: cheaper than the default 100000 Monte-Carlo flips, and
#: free of Monte-Carlo error, which matters at the few seeds compared here).
EXACT_SIGN_FLIP_MAX_N = 12

# Number of float64 cells materialised at once when resampling (scipy's
# ``batch``), so that memory stays bounded for large n or many resamples.
# It depends only on n, so the random stream, and with it the result, is a
# function of the input and the seed alone.
_BLOCK_CELLS = 1 << 21


# --------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------


def _as_1d_finite(values, name: str) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"`{name}` must be a 1-D array of numbers: {exc}") from None
    if arr.ndim != 1:
        raise ValueError(f"`{name}` must be 1-D, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"`{name}` is empty")
    if np.isnan(arr).any():
        raise ValueError(f"`{name}` contains NaN ({int(np.isnan(arr).sum())} of {arr.size} entries)")
    if not np.isfinite(arr).all():
        raise ValueError(f"`{name}` contains infinite values")
    return arr


def _check_confidence(confidence, name: str = "confidence") -> float:
    try:
        c = float(confidence)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a number in (0, 1), got {confidence!r}") from None
    if not 0.0 < c < 1.0:
        raise ValueError(f"`{name}` must be in (0, 1), got {confidence!r}")
    return c


def _check_positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"`{name}` must be a positive integer, got {value!r}")
    return int(value)


def _as_float_array(values, name: str) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"`{name}` must be an array of numbers: {exc}") from None
    return arr


# --------------------------------------------------------------------------
# Interval and bootstrap
# --------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Interval:
    """A mean with a two-sided confidence interval."""

    mean: float
    low: float
    high: float
    n: int
    confidence: float

    def format(self, digits: int = 1, scale: float = 1.0, unit: str = "", signed: bool = False) -> str:
        """``"46.1 [40.2, 51.0]"``; values are multiplied by ``scale`` first; ``signed``: the mean
        with its sign (``"+12.3 [4.1, 20.0]"``, a difference).

        A non-empty ``unit`` is appended after one space (``"46.1 [40.2, 51.0] pp"``).  A point
        (``low == high``: one value, or all values equal) is its mean alone (``"46.1"``).
        """
        suffix = f" {unit}" if unit else ""
        m = f"{self.mean * scale:{'+' if signed else ''}.{digits}f}"
        if self.low == self.high:
            return f"{m}{suffix}"
        return f"{m} [{self.low * scale:.{digits}f}, {self.high * scale:.{digits}f}]{suffix}"

    @classmethod
    def point(cls, value: float) -> "Interval":
        """One number as an interval of itself (a model-based row: no seeds to resample)."""
        return cls(mean=float(value), low=float(value), high=float(value), n=1, confidence=0.95)

    def __str__(self) -> str:  # pragma: no cover - convenience
        return self.format()


def _mean(x, axis=-1):
    """The statistic handed to scipy: vectorised (``axis``), so scipy calls it once per batch."""
    return np.mean(x, axis=axis)


def _batch(n: int, per_observation: int = 1) -> int:
    """Resamples per scipy batch so that one batch holds about ``_BLOCK_CELLS`` floats."""
    return max(1, _BLOCK_CELLS // (per_observation * n))


def bootstrap_ci(
    values,
    confidence: float = 0.95,
    n_resamples: int = 10_000,
    seed: int = 0,
    method: str = "percentile",
) -> Interval:
    """Mean of ``values`` with a bootstrap confidence interval (:func:`scipy.stats.bootstrap`).

    ``values`` is 1-D and finite (NaN or inf raise ``ValueError`` naming
    ``values``, where scipy would propagate NaN silently).  Resampling is
    with replacement over the values; the interval is ``"percentile"`` or
    ``"bca"`` (see the module docstring).  Deterministic given ``seed``: scipy
    draws from a fresh ``numpy.random.default_rng(seed)``.  With one value, or
    all values equal, ``low == high == mean`` (scipy rejects n = 1 and gives
    NaN with a warning for BCa on constant data).
    """
    x = _as_1d_finite(values, "values")
    c = _check_confidence(confidence)
    n_resamples = _check_positive_int(n_resamples, "n_resamples")
    if method not in ("percentile", "bca"):
        raise ValueError(f"`method` must be 'percentile' or 'bca', got {method!r}")

    n = x.size
    mean = float(x.mean())
    if n == 1 or np.all(x == x[0]):
        return Interval(mean=mean, low=mean, high=mean, n=n, confidence=c)

    common = dict(vectorized=True, confidence_level=c, batch=_batch(n))
    with warnings.catch_warnings():
        # The inputs are finite, so scipy's RuntimeWarnings only come from the
        # degenerate cases handled here (a NaN BCa interval, or the standard
        # error of a single resample, which this function does not report).
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.simplefilter("ignore", scipy.stats.DegenerateDataWarning)
        res = scipy.stats.bootstrap(
            (x,),
            _mean,
            n_resamples=n_resamples,
            method="BCa" if method == "bca" else "percentile",
            rng=np.random.default_rng(seed),
            **common,
        )
        low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if not (np.isfinite(low) and np.isfinite(high)):
            # BCa's bias correction is infinite (every bootstrap mean on one side
            # of the mean): the percentile interval of the same resamples instead.
            res = scipy.stats.bootstrap(
                (x,), _mean, n_resamples=0, method="percentile", bootstrap_result=res, **common
            )
            low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    # guard against rounding putting the mean a hair outside [low, high]
    return Interval(mean=mean, low=min(low, mean), high=max(high, mean), n=n, confidence=c)


# --------------------------------------------------------------------------
# paired comparison
# --------------------------------------------------------------------------


def _sign_flip_p(d: np.ndarray, n_permutations: int, seed: int) -> float:
    """Two-sided sign-flip p-value of ``mean(d)`` by :func:`scipy.stats.permutation_test`.

    ``permutation_type="samples"`` on the single sample ``d`` flips the sign
    of each difference independently, which is the paired test's null
    (``a[i]`` and ``b[i]`` exchangeable within each seed).

    * ``n <= EXACT_SIGN_FLIP_MAX_N`` (12): ``n_resamples = 2**n``, which makes
      scipy enumerate every sign vector once, so the p-value is exact and
      involves no randomness.
    * larger n: ``n_resamples = n_permutations`` random sign vectors from
      ``default_rng(seed)`` (Monte Carlo, deterministic for the seed), with
      scipy's ``(k + 1) / (n_permutations + 1)`` one-sided counts.  If
      ``n_permutations >= 2**n`` scipy switches to the exact test on its own
      (it never draws more resamples than there are distinct flips).

    Two-sided is scipy's ``2 * min(P(T <= t), P(T >= t))`` clipped to 1; the
    sign-flip null is symmetric, so in the exact case this is ``P(|T| >= |t|)``.
    Null values within ``100 eps`` of ``t`` count as ties (scipy's rule).
    scipy needs two observations: with n = 1 the two flips give ``p = 1``.
    """
    n = d.size
    if n == 1:
        return 1.0
    n_resamples = 2**n if n <= EXACT_SIGN_FLIP_MAX_N else n_permutations
    res = scipy.stats.permutation_test(
        (d,),
        _mean,
        permutation_type="samples",
        vectorized=True,
        n_resamples=n_resamples,
        batch=_batch(n, per_observation=2),  # scipy stacks d and -d
        alternative="two-sided",
        rng=np.random.default_rng(seed),
    )
    return float(res.pvalue)


def _format_p(p: float) -> str:
    if not np.isfinite(p):
        return "n/a"
    if p >= 0.001 or p == 0.0:
        return f"{p:.3f}"
    return f"{p:.1e}"


@dataclasses.dataclass(frozen=True)
class PairedComparison:
    """Result of :func:`paired_comparison` (differences are ``a - b``)."""

    mean_difference: float
    interval: Interval
    p_value: float
    wilcoxon_p: float
    n: int
    direction: str
    significant: bool
    alpha: float

    def summary(
        self,
        name_a: str = "a",
        name_b: str = "b",
        digits: int = 1,
        scale: float = 1.0,
        unit: str = "",
    ) -> str:
        """One sentence, e.g.

        ``"filtered − one-step: +12.3 [4.1, 20.0] pp, p = 0.031 (sign-flip),
        Wilcoxon p = 0.062: filtered > one-step, significant at 0.05"``.

        ``direction`` names the sign of the observed mean difference; whether
        it is a claim is said by "significant" / "not significant".
        """
        suffix = f" {unit}" if unit else ""
        diff = f"{self.mean_difference * scale:+.{digits}f}"
        if self.n > 1:
            lo = f"{self.interval.low * scale:.{digits}f}"
            hi = f"{self.interval.high * scale:.{digits}f}"
            diff += f" [{lo}, {hi}]"
        diff += suffix
        if self.n == 1:
            diff += " (n=1)"
        if self.direction == "a > b":
            direction = f"{name_a} > {name_b}"
        elif self.direction == "a < b":
            direction = f"{name_a} < {name_b}"
        else:
            direction = "no difference"
        verdict = "significant" if self.significant else "not significant"
        return (
            f"{name_a} \u2212 {name_b}: {diff}, p = {_format_p(self.p_value)} (sign-flip), "
            f"Wilcoxon p = {_format_p(self.wilcoxon_p)}: {direction}, {verdict} at {self.alpha:g}"
        )


def paired_comparison(
    a,
    b,
    confidence: float = 0.95,
    alpha: float = 0.05,
    n_resamples: int = 10_000,
    seed: int = 0,
    *,
    method: str = "percentile",
    n_permutations: int = 100_000,
) -> PairedComparison:
    """Compare ``a`` and ``b`` paired by seed (``a[i]`` and ``b[i]`` share seed i).

    * ``interval``: bootstrap CI (``method``) of the mean of ``d = a - b``;
    * ``p_value``: two-sided sign-flip permutation test of ``mean(d)``
      (:func:`scipy.stats.permutation_test`), exact over all ``2**n`` sign
      flips for ``n <= 12``, otherwise ``n_permutations`` Monte-Carlo flips
      drawn from ``seed`` (exact again if ``n_permutations >= 2**n``);
    * ``wilcoxon_p``: ``scipy.stats.wilcoxon(d)`` with its defaults (exact
      where scipy can be); NaN if every difference is 0;
    * ``direction``: sign of ``mean(d)`` ("a > b", "a < b", "no difference");
    * ``significant``: ``p_value < alpha``.

    At small n the percentile bootstrap interval is somewhat too narrow (see
    the module docstring), so it can exclude 0 while ``p_value >= alpha``;
    ``significant`` follows the permutation test, not the interval.
    """
    x = _as_1d_finite(a, "a")
    y = _as_1d_finite(b, "b")
    if x.size != y.size:
        raise ValueError(f"`a` and `b` must have the same length, got len(a)={x.size} and len(b)={y.size}")
    alpha = _check_confidence(alpha, "alpha")
    n_permutations = _check_positive_int(n_permutations, "n_permutations")
    d = x - y
    n = d.size

    interval = bootstrap_ci(d, confidence=confidence, n_resamples=n_resamples, seed=seed, method=method)
    mean_difference = interval.mean
    p_value = _sign_flip_p(d, n_permutations, seed)

    if np.all(d == 0):
        wilcoxon_p = math.nan
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            wilcoxon_p = float(scipy.stats.wilcoxon(d).pvalue)

    if mean_difference > 0:
        direction = "a > b"
    elif mean_difference < 0:
        direction = "a < b"
    else:
        direction = "no difference"

    return PairedComparison(
        mean_difference=mean_difference,
        interval=interval,
        p_value=p_value,
        wilcoxon_p=wilcoxon_p,
        n=n,
        direction=direction,
        significant=bool(p_value < alpha),
        alpha=alpha,
    )


# --------------------------------------------------------------------------
# best-of selection and chance level
# --------------------------------------------------------------------------


def best_of(scores, axis: int = -1, higher_is_better: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """THE selection routine: best value and its index along ``axis``.

    ``scores`` holds evaluation scores over checkpoints, e.g. shape
    ``(runs, n_evals)``.  NaN entries are ignored (nanmax / nanmin); a slice
    that is entirely NaN raises ``ValueError``.  Ties go to the first (earliest)
    index.  Returns ``(best, index)`` with ``axis`` removed.
    """
    arr = _as_float_array(scores, "scores")
    if arr.ndim == 0:
        raise ValueError("`scores` must have at least one dimension")
    ax = _normalize_axis(axis, arr.ndim, "scores", arr.shape)
    if arr.shape[ax] == 0:
        raise ValueError(f"`scores` has no entries along axis {axis} (shape {arr.shape})")
    nan = np.isnan(arr)
    all_nan = nan.all(axis=ax)
    if np.any(all_nan):
        raise ValueError(
            f"`scores` has {int(np.sum(all_nan))} all-NaN slice(s) along axis {axis} (shape {arr.shape}); "
            "cannot select a best checkpoint"
        )
    if higher_is_better:
        index = np.argmax(np.where(nan, -np.inf, arr), axis=ax)
    else:
        index = np.argmin(np.where(nan, np.inf, arr), axis=ax)
    # argmax over a -inf fill could land on a NaN cell when the only non-NaN
    # values are -inf; nanargmax semantics: pick the first non-NaN instead.
    picked = np.take_along_axis(arr, np.expand_dims(index, ax), axis=ax)
    if np.isnan(picked).any():
        first_valid = np.argmax(~nan, axis=ax)
        index = np.where(np.isnan(np.squeeze(picked, axis=ax)), first_valid, index)
        picked = np.take_along_axis(arr, np.expand_dims(index, ax), axis=ax)
    best = np.squeeze(picked, axis=ax)
    return best, index


def _normalize_axis(axis, ndim: int, name: str, shape: tuple) -> int:
    if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)):
        raise ValueError(f"`axis` must be an integer, got {axis!r}")
    if not -ndim <= axis < ndim:
        raise ValueError(f"`axis`={axis} is out of range for `{name}` of shape {shape}")
    return int(axis) % ndim


def best_of_selected(select_scores, report_scores, axis: int = -1, higher_is_better: bool = True) -> np.ndarray:
    """Select the best checkpoint on ``select_scores``, report ``report_scores`` there.

    E.g. best-of selected on record X, reported on record Y.  The two arrays
    must have the same shape.  Selection is done by :func:`best_of` (NaNs in
    ``select_scores`` are ignored); a NaN in ``report_scores`` at the selected
    index is returned as NaN.
    """
    sel = _as_float_array(select_scores, "select_scores")
    rep = _as_float_array(report_scores, "report_scores")
    if sel.shape != rep.shape:
        raise ValueError(
            f"`select_scores` and `report_scores` must have the same shape, got {sel.shape} and {rep.shape}"
        )
    if sel.ndim == 0:
        raise ValueError("`select_scores` must have at least one dimension")
    _, index = best_of(sel, axis=axis, higher_is_better=higher_is_better)
    ax = _normalize_axis(axis, sel.ndim, "select_scores", sel.shape)
    return np.squeeze(np.take_along_axis(rep, np.expand_dims(index, ax), axis=ax), axis=ax)


def chance_level(
    untrained_scores,
    axis: int = -1,
    higher_is_better: bool = True,
    confidence: float = 0.95,
    seed: int = 0,
    *,
    n_resamples: int = 10_000,
    method: str = "percentile",
) -> Interval:
    """Chance level of "best of training": :func:`best_of` on untrained networks.

    ``untrained_scores`` has shape ``(n_networks, n_evals)``; the best over
    ``axis`` (the evaluations) is taken per network with the very same
    :func:`best_of` used for trained runs, then :func:`bootstrap_ci` over
    networks gives the interval.
    """
    arr = _as_float_array(untrained_scores, "untrained_scores")
    if arr.ndim != 2:
        raise ValueError(f"`untrained_scores` must be 2-D (n_networks, n_evals), got shape {arr.shape}")
    best, _ = best_of(arr, axis=axis, higher_is_better=higher_is_better)
    if not np.all(np.isfinite(best)):
        raise ValueError("`untrained_scores` gives a non-finite best score for some network")
    return bootstrap_ci(best, confidence=confidence, n_resamples=n_resamples, seed=seed, method=method)


# --------------------------------------------------------------------------
# multiple comparisons
# --------------------------------------------------------------------------


def holm_bonferroni(p_values, alpha: float = 0.05) -> np.ndarray:
    """Holm's step-down procedure: which hypotheses are rejected at family-wise ``alpha``.

    Sort the m p-values ascending; reject ``p_(k)`` (k = 1..m) while
    ``p_(k) <= alpha / (m - k + 1)`` and stop at the first that fails.
    Returns a boolean array in the input order.
    """
    p = _as_float_array(p_values, "p_values")
    if p.ndim != 1:
        raise ValueError(f"`p_values` must be 1-D, got shape {p.shape}")
    if np.isnan(p).any():
        raise ValueError("`p_values` contains NaN")
    if np.any((p < 0) | (p > 1)):
        raise ValueError("`p_values` must lie in [0, 1]")
    alpha = _check_confidence(alpha, "alpha")
    m = p.size
    reject = np.zeros(m, dtype=bool)
    if m == 0:
        return reject
    order = np.argsort(p, kind="stable")
    thresholds = alpha / (m - np.arange(m))
    passed = p[order] <= thresholds
    n_reject = m if passed.all() else int(np.argmin(passed))
    reject[order[:n_reject]] = True
    return reject
