"""Tests for jaxrl_delay.stats (fast: numpy/scipy only)."""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pytest
import scipy.stats

from jaxrl_delay import stats
from jaxrl_delay.stats import (
    Interval,
    best_of,
    best_of_selected,
    bootstrap_ci,
    chance_level,
    holm_bonferroni,
    paired_comparison,
)

# --------------------------------------------------------------------------
# bootstrap_ci
# --------------------------------------------------------------------------


def _coverage(n: int, method: str, n_datasets: int = 400, seed: int = 1234) -> float:
    rng = np.random.default_rng(seed)
    true_mean = 3.0
    hits = 0
    for i in range(n_datasets):
        x = rng.normal(true_mean, 2.0, size=n)
        ci = bootstrap_ci(x, confidence=0.95, n_resamples=2000, seed=i, method=method)
        hits += ci.low <= true_mean <= ci.high
    return hits / n_datasets


# Why these bands.  For normal data the percentile bootstrap of the mean behaves
# like a z-interval built on the plug-in (divide-by-n) standard deviation, so its
# coverage is about P(|t_{n-1}| < 1.96 * sqrt((n-1)/n)):  ~0.90 at n=10 and
# ~0.93 at n=20 -- below the nominal 0.95.  BCa corrects bias and skewness but
# not this small-sample variance shrinkage, so it is in the same place for
# normal data.  With 400 datasets the binomial standard error of a coverage
# estimate is ~0.013-0.015.
#   n=20: band [0.88, 0.98] is about -4 sd .. +4 sd around 0.93.
#   n=10: expected ~0.90, so [0.88, 0.98] would sit only ~1.5 sd below it; we
#         use [0.85, 0.97] instead (~ -3.5 sd .. +4.5 sd) rather than tune a
#         seed until the tighter band happens to pass.
@pytest.mark.parametrize("method", ["percentile", "bca"])
def test_coverage_n20(method):
    cov = _coverage(20, method)
    assert 0.88 <= cov <= 0.98, cov


@pytest.mark.parametrize("method", ["percentile", "bca"])
def test_coverage_n10(method):
    cov = _coverage(10, method)
    assert 0.85 <= cov <= 0.97, cov


def test_bca_matches_scipy_bootstrap_bca():
    # Another random stream (rng 5 against seed 3), so agreement is up to
    # Monte-Carlo error: with 20000 resamples each the end points agree to a few
    # percent of the width.
    rng = np.random.default_rng(7)
    x = rng.exponential(1.0, size=12)  # skewed, so BCa differs from percentile
    ours = bootstrap_ci(x, n_resamples=20_000, seed=3, method="bca")
    ref = scipy.stats.bootstrap(
        (x,), np.mean, n_resamples=20_000, method="BCa", confidence_level=0.95, rng=np.random.default_rng(5)
    ).confidence_interval
    width = ref.high - ref.low
    assert abs(ours.low - ref.low) < 0.05 * width
    assert abs(ours.high - ref.high) < 0.05 * width
    perc = bootstrap_ci(x, n_resamples=20_000, seed=3, method="percentile")
    assert (ours.low, ours.high) != (perc.low, perc.high)


@pytest.mark.parametrize("method, scipy_method", [("percentile", "percentile"), ("bca", "BCa")])
def test_seed_means_default_rng_of_seed(method, scipy_method):
    # `seed` is documented as scipy drawing from default_rng(seed); n = 12 and
    # 20000 resamples fit in one batch, so the call below sees the same stream.
    x = np.random.default_rng(8).exponential(1.0, size=12)
    ours = bootstrap_ci(x, n_resamples=20_000, seed=3, method=method)
    ref = scipy.stats.bootstrap(
        (x,), np.mean, n_resamples=20_000, method=scipy_method, rng=np.random.default_rng(3)
    ).confidence_interval
    assert ours.low == pytest.approx(ref.low, rel=1e-12)
    assert ours.high == pytest.approx(ref.high, rel=1e-12)


def test_bootstrap_basic_properties():
    x = [1.0, 2.0, 4.0, 7.0, 11.0]
    ci = bootstrap_ci(x, n_resamples=3000, seed=0)
    assert ci.mean == pytest.approx(5.0)
    assert ci.low < ci.mean < ci.high
    assert ci.n == 5 and ci.confidence == 0.95
    # deterministic given seed, different for another seed
    assert bootstrap_ci(x, n_resamples=3000, seed=0) == ci
    assert bootstrap_ci(x, n_resamples=3000, seed=1) != ci
    # wider at higher confidence
    wide = bootstrap_ci(x, confidence=0.99, n_resamples=3000, seed=0)
    assert wide.low <= ci.low and wide.high >= ci.high


@pytest.mark.parametrize("method", ["percentile", "bca"])
def test_bootstrap_degenerate(method):
    # scipy rejects n = 1 and returns NaN (with a warning) for BCa on constant data
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        one = bootstrap_ci([3.5], method=method)
        assert one.low == one.high == one.mean == 3.5 and one.n == 1
        const = bootstrap_ci([2.0] * 6, method=method)
        assert const.low == const.high == const.mean == 2.0
        # a single resample: BCa's bias correction is infinite, so the
        # percentile interval of that resample is returned, finite and silent
        tiny = bootstrap_ci([1.0, 2.0], n_resamples=1, method=method)
        assert np.isfinite(tiny.low) and np.isfinite(tiny.high)
        assert tiny.low <= tiny.mean <= tiny.high


def test_interval_format():
    iv = Interval(mean=46.12, low=40.21, high=51.04, n=5, confidence=0.95)
    assert iv.format() == "46.1 [40.2, 51.0]"
    assert iv.format(digits=2) == "46.12 [40.21, 51.04]"
    frac = Interval(mean=0.4612, low=0.4021, high=0.5104, n=5, confidence=0.95)
    assert frac.format(scale=100, unit="%") == "46.1 [40.2, 51.0] %"
    single = Interval(mean=46.12, low=46.12, high=46.12, n=1, confidence=0.95)
    assert single.format() == "46.1"
    assert Interval.point(46.12) == single
    assert "[" not in single.format(unit="pp")


# --------------------------------------------------------------------------
# paired_comparison
# --------------------------------------------------------------------------


def _scipy_sign_flip(a, b):
    def stat(x, y, axis=-1):
        return np.mean(x - y, axis=axis)

    return scipy.stats.permutation_test(
        (a, b), stat, permutation_type="samples", alternative="two-sided", n_resamples=np.inf, vectorized=True
    ).pvalue


# n = 16 is above the always-exact range, but the default n_permutations
# (100000) covers all 2**16 flips, so scipy runs the exact test there as well.
@pytest.mark.parametrize("n, seed", [(3, 0), (5, 1), (7, 2), (10, 3), (12, 4), (16, 5)])
def test_sign_flip_matches_scipy_permutation_test(n, seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(0.0, 1.0, n)
    b = a - 0.4 + rng.normal(0.0, 1.0, n)
    res = paired_comparison(a, b, n_resamples=500)
    assert abs(res.p_value - _scipy_sign_flip(a, b)) <= 1e-12
    assert res.wilcoxon_p == scipy.stats.wilcoxon(a, b).pvalue
    assert res.n == n


def test_sign_flip_matches_scipy_with_ties():
    # integer scores (e.g. counts of successes) give tied |differences|
    rng = np.random.default_rng(11)
    a = rng.integers(0, 6, 9).astype(float)
    b = rng.integers(0, 6, 9).astype(float)
    res = paired_comparison(a, b, n_resamples=500)
    assert abs(res.p_value - _scipy_sign_flip(a, b)) <= 1e-12
    if np.any(a != b):
        assert res.wilcoxon_p == scipy.stats.wilcoxon(a, b).pvalue


def _exact_sign_flip_loop(d):
    """P(|mean(s * d)| >= |mean(d)|) over all 2**n sign vectors s, one at a time."""
    n = len(d)
    observed = abs(sum(d) / n)
    hits = 0
    for signs in itertools.product((1.0, -1.0), repeat=n):
        stat = abs(sum(s * x for s, x in zip(signs, d)) / n)
        hits += stat >= observed - 1e-9 * observed  # theoretically equal values tie
    return hits / 2**n


@pytest.mark.parametrize(
    "n, shift, integer",
    [(2, 0.5, False), (4, 0.0, False), (7, 0.6, False), (9, 0.0, True), (10, 1.2, False), (12, 0.3, False),
     (12, 0.0, True)],  # integer differences: zeros and tied |d|
)
def test_sign_flip_exact_for_n_up_to_12_equals_plain_enumeration(n, shift, integer):
    rng = np.random.default_rng(100 + n)
    d = rng.integers(-3, 4, n).astype(float) if integer else rng.normal(shift, 1.0, n)
    expected = _exact_sign_flip_loop(d.tolist())
    # exact: the same for any seed or n_permutations (no randomness involved)
    for seed, n_perm in ((0, 100_000), (7, 10)):
        res = paired_comparison(d, np.zeros(n), n_resamples=200, seed=seed, n_permutations=n_perm)
        assert res.p_value == pytest.approx(expected, abs=1e-15), (seed, n_perm)


def test_sign_flip_monte_carlo_for_large_n():
    n = 18  # > 12 and 2**18 > n_permutations: Monte-Carlo path; exact enumeration done here
    rng = np.random.default_rng(21)
    d = rng.normal(0.35, 1.0, n)
    codes = np.arange(2**n)[:, None]
    signs = 1.0 - 2.0 * ((codes >> np.arange(n)) & 1)
    null = np.abs(signs @ d) / n
    exact = np.mean(null >= abs(d.mean()) * (1 - 1e-12))
    res = paired_comparison(d, np.zeros(n), n_resamples=500, n_permutations=20_000, seed=4)
    # The estimate is scipy's 2 * (k + 1) / (N + 1), with k ~ Binomial(N, exact / 2):
    # standard error sqrt(exact * (2 - exact) / N), bias 2 / (N + 1) ~ 1e-4.
    se = math.sqrt(exact * (2 - exact) / 20_000)
    assert abs(res.p_value - exact) < 4 * se + 2e-4
    assert res.p_value > 0
    again = paired_comparison(d, np.zeros(n), n_resamples=500, n_permutations=20_000, seed=4)
    assert again.p_value == res.p_value
    other = paired_comparison(d, np.zeros(n), n_resamples=500, n_permutations=20_000, seed=5)
    assert other.p_value != res.p_value


def test_paired_clear_shift_is_significant():
    rng = np.random.default_rng(0)
    b = rng.normal(0.5, 0.1, 10)
    a = b + 0.12 + rng.normal(0.0, 0.02, 10)
    res = paired_comparison(a, b, n_resamples=2000)
    assert res.significant and res.p_value < 0.01
    assert res.p_value == pytest.approx(2 / 2**10)  # every difference positive
    assert res.direction == "a > b"
    assert res.mean_difference == pytest.approx(np.mean(a - b))
    assert res.interval.low > 0
    rev = paired_comparison(b, a, n_resamples=2000)
    assert rev.direction == "a < b" and rev.significant
    assert rev.mean_difference == pytest.approx(-res.mean_difference)


def test_paired_zero_shift_not_significant():
    rng = np.random.default_rng(3)
    base = rng.normal(0.5, 0.2, 10)
    a = base + rng.normal(0.0, 0.05, 10)
    b = base + rng.normal(0.0, 0.05, 10)
    res = paired_comparison(a, b, n_resamples=2000)
    assert not res.significant and res.p_value > 0.05
    # NB: with this seed the percentile CI just excludes 0 while the exact
    # sign-flip p is 0.084 -- the small-n bootstrap interval is too narrow
    # (see the coverage tests); significance is decided by the permutation test.
    # exactly symmetric differences: mean 0, p = 1, "no difference"
    d = np.array([1.0, -1.0, 2.0, -2.0, 3.0, -3.0])
    sym = paired_comparison(d, np.zeros(6), n_resamples=500)
    assert sym.mean_difference == 0.0 and sym.p_value == 1.0
    assert sym.direction == "no difference" and not sym.significant


def test_paired_all_zero_differences():
    a = np.array([0.3, 0.5, 0.7, 0.9])
    res = paired_comparison(a, a.copy(), n_resamples=500)
    assert math.isnan(res.wilcoxon_p)
    assert res.p_value == 1.0 and res.direction == "no difference" and not res.significant
    assert res.interval.low == res.interval.high == 0.0
    assert "Wilcoxon p = n/a" in res.summary()


def test_paired_single_pair():
    res = paired_comparison([0.7], [0.4], n_resamples=100)
    assert res.n == 1 and res.p_value == 1.0 and not res.significant
    assert "(n=1)" in res.summary()


def test_summary_contains_numbers():
    rng = np.random.default_rng(5)
    b = rng.uniform(0.3, 0.5, 8)
    a = b + 0.12 + rng.normal(0, 0.03, 8)
    res = paired_comparison(a, b, n_resamples=2000)
    s = res.summary("filtered", "one-step", digits=1, scale=100, unit="pp")
    assert s.startswith("filtered \u2212 one-step: ")
    assert f"{100 * res.mean_difference:+.1f}" in s
    assert f"[{100 * res.interval.low:.1f}, {100 * res.interval.high:.1f}] pp" in s
    assert f"p = {res.p_value:.3f} (sign-flip)" in s
    assert f"Wilcoxon p = {res.wilcoxon_p:.3f}" in s
    assert "filtered > one-step, significant at 0.05" in s
    noisy = paired_comparison(a, a + rng.normal(0, 0.05, 8), alpha=0.01, n_resamples=500)
    assert "not significant at 0.01" in noisy.summary() or noisy.p_value < 0.01


# --------------------------------------------------------------------------
# best_of / best_of_selected / chance_level
# --------------------------------------------------------------------------


def test_best_of_values_indices_and_nan():
    scores = np.array([[0.1, 0.5, np.nan, 0.3], [np.nan, 0.2, 0.9, 0.9], [0.4, np.nan, np.nan, np.nan]])
    best, idx = best_of(scores)
    np.testing.assert_array_equal(best, [0.5, 0.9, 0.4])
    np.testing.assert_array_equal(idx, [1, 2, 0])  # ties -> earliest index
    lo, lo_idx = best_of(scores, higher_is_better=False)
    np.testing.assert_array_equal(lo, [0.1, 0.2, 0.4])
    np.testing.assert_array_equal(lo_idx, [0, 1, 0])
    col, col_idx = best_of(scores, axis=0)
    np.testing.assert_array_equal(col, [0.4, 0.5, 0.9, 0.9])
    np.testing.assert_array_equal(col_idx, [2, 0, 1, 1])
    b1, i1 = best_of([3.0, 7.0, 5.0])
    assert float(b1) == 7.0 and int(i1) == 1
    # -inf with NaN: the NaN must never be "selected"
    b2, i2 = best_of([np.nan, -np.inf, np.nan])
    assert float(b2) == -np.inf and int(i2) == 1


def test_best_of_all_nan_raises():
    with pytest.raises(ValueError, match="scores.*all-NaN"):
        best_of(np.array([[0.1, 0.2], [np.nan, np.nan]]))
    with pytest.raises(ValueError, match="scores"):
        best_of(np.zeros((2, 0)))
    with pytest.raises(ValueError, match="axis"):
        best_of(np.zeros((2, 3)), axis=2)


def test_best_of_selected_reports_at_selected_index():
    select = np.array([[0.1, 0.8, 0.3], [0.6, np.nan, 0.2]])
    report = np.array([[10.0, 20.0, 30.0], [40.0, 50.0, 60.0]])
    np.testing.assert_array_equal(best_of_selected(select, report), [20.0, 40.0])
    np.testing.assert_array_equal(best_of_selected(select, report, higher_is_better=False), [10.0, 60.0])
    np.testing.assert_array_equal(best_of_selected(select.T, report.T, axis=0), [20.0, 40.0])
    with pytest.raises(ValueError, match="select_scores.*report_scores"):
        best_of_selected(select, report[:, :2])


def test_selection_goes_through_best_of(monkeypatch):
    calls = []
    original = stats.best_of

    def spy(scores, axis=-1, higher_is_better=True):
        calls.append((np.asarray(scores).shape, axis, higher_is_better))
        return original(scores, axis=axis, higher_is_better=higher_is_better)

    monkeypatch.setattr(stats, "best_of", spy)

    untrained = np.random.default_rng(0).uniform(0, 0.2, size=(6, 5))
    stats.chance_level(untrained, higher_is_better=False, seed=1)
    assert calls == [((6, 5), -1, False)]

    calls.clear()
    stats.best_of_selected(untrained, untrained * 2, axis=0)
    assert calls == [((6, 5), 0, True)]


def test_chance_level_is_bootstrap_of_best_of():
    rng = np.random.default_rng(2)
    untrained = rng.uniform(0, 0.1, size=(8, 12))
    untrained[0, 3] = np.nan
    best, _ = best_of(untrained)
    ci = chance_level(untrained, seed=3, n_resamples=2000)
    assert ci == bootstrap_ci(best, seed=3, n_resamples=2000)
    assert ci.n == 8 and ci.mean == pytest.approx(np.nanmax(untrained, axis=1).mean())
    low = chance_level(untrained, higher_is_better=False, n_resamples=2000)
    assert low.mean == pytest.approx(np.nanmin(untrained, axis=1).mean())
    with pytest.raises(ValueError, match="untrained_scores"):
        chance_level(untrained[0])
    with pytest.raises(ValueError, match="all-NaN"):
        chance_level(np.full((3, 4), np.nan))


# --------------------------------------------------------------------------
# holm_bonferroni
# --------------------------------------------------------------------------


def test_holm_bonferroni_hand_worked():
    # m = 4, alpha = 0.05.  Sorted: 0.005 <= 0.05/4 = 0.0125 reject;
    # 0.01 <= 0.05/3 = 0.0167 reject; 0.03 > 0.05/2 = 0.025 stop -> 0.03 and
    # 0.04 are kept even though 0.04 <= 0.05/1 (step-down stops at first failure).
    p = [0.01, 0.04, 0.03, 0.005]
    np.testing.assert_array_equal(holm_bonferroni(p), [True, False, False, True])
    # boundary: p equal to its threshold is rejected (<=)
    np.testing.assert_array_equal(holm_bonferroni([0.05, 0.025]), [True, True])
    np.testing.assert_array_equal(holm_bonferroni([0.2, 0.001]), [False, True])
    np.testing.assert_array_equal(holm_bonferroni([0.001, 0.002, 0.003], alpha=0.01), [True, True, True])
    assert holm_bonferroni([]).dtype == bool and holm_bonferroni([]).size == 0
    assert holm_bonferroni([0.01, 0.02]).dtype == bool


# --------------------------------------------------------------------------
# bad inputs
# --------------------------------------------------------------------------


def test_bad_inputs_name_the_argument():
    with pytest.raises(ValueError, match="`values` is empty"):
        bootstrap_ci([])
    with pytest.raises(ValueError, match="`values` contains NaN"):
        bootstrap_ci([1.0, np.nan, 2.0])
    with pytest.raises(ValueError, match="`values`.*infinite"):
        bootstrap_ci([1.0, np.inf])
    with pytest.raises(ValueError, match="`values` must be 1-D"):
        bootstrap_ci(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="`confidence`"):
        bootstrap_ci([1.0, 2.0], confidence=1.5)
    with pytest.raises(ValueError, match="`method`"):
        bootstrap_ci([1.0, 2.0], method="bootstrap-t")
    with pytest.raises(ValueError, match="`n_resamples`"):
        bootstrap_ci([1.0, 2.0], n_resamples=0)
    with pytest.raises(ValueError, match=r"len\(a\)=3 and len\(b\)=4"):
        paired_comparison([1.0, 2.0, 3.0], [1.0, 2.0, 3.0, 4.0])
    with pytest.raises(ValueError, match="`b` contains NaN"):
        paired_comparison([1.0, 2.0], [1.0, np.nan])
    with pytest.raises(ValueError, match="`a` is empty"):
        paired_comparison([], [])
    with pytest.raises(ValueError, match="`alpha`"):
        paired_comparison([1.0, 2.0], [0.0, 1.0], alpha=0.0)
    with pytest.raises(ValueError, match="`scores`"):
        best_of(5.0)
    with pytest.raises(ValueError, match="`p_values` contains NaN"):
        holm_bonferroni([0.01, np.nan])
    with pytest.raises(ValueError, match="`p_values` must lie in"):
        holm_bonferroni([0.01, 1.5])
