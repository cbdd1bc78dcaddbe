"""Tests for jaxrl_delay.baselines.bounds: the clairvoyant LP bound and the tuned LQR (a baseline).

Every independent reference here is built from :func:`jaxrl_delay.physics.simulation.simulate` at the
record's own sample interval (forces held over each control step of 0.01 s = 2 record samples),
never from the module's own response code.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import linprog

from jaxrl_delay.baselines import bounds as B
from jaxrl_delay.physics.ground_motion import (
    GroundMotion,
    default_motion,
    synthetic_motion,
)
from jaxrl_delay.physics.simulation import simulate
from jaxrl_delay.physics.structure import discretise, preset

CONTROL_DT = 0.01


def per_step_response(structure, motion, forces):
    """Monitored displacement [m] at the end of each control step, by ``simulate``.

    ``forces`` [N]: one per control step, held over the step's record samples.
    """
    sub = round(CONTROL_DT / motion.dt)
    steps = len(forces)
    assert motion.n_samples > steps * sub, "the record must cover the episode"
    f = np.zeros(motion.n_samples)
    f[: steps * sub] = np.repeat(np.asarray(forces, np.float64), sub)
    response = simulate(structure, motion, forces=f)
    return response.displacement[sub * np.arange(1, steps + 1), structure.monitored]


def impulse_columns(structure, motion, steps, first):
    """(steps, steps - first): column j is the response to 1 N held over control step first + j."""
    quiet = GroundMotion(motion.dt, np.zeros(motion.n_samples))
    cols = []
    for j in range(first, steps):
        unit = np.zeros(steps)
        unit[j] = 1.0
        cols.append(per_step_response(structure, quiet, unit))
    return np.array(cols).T


@pytest.fixture(scope="module")
def strong_short():
    """1 s of the default motion's strong phase, from rest: a strong response within 40 steps."""
    gm = default_motion()
    return GroundMotion(gm.dt, gm.acceleration[800:1000], name="default motion, 4-5 s")


# --------------------------------------------------------------------------------------
# The clairvoyant bound
# --------------------------------------------------------------------------------------


def test_lp_matches_an_independent_dense_lp(strong_short):
    structure = preset("paper_matched")
    steps, delay, force_max = 40, 5, 1000.0
    bound = B.clairvoyant_bound(structure, strong_short, delay_s=delay * CONTROL_DT, force_max=force_max,
                                episode_steps=steps)
    # The dense Toeplitz form, from simulate, solved by HiGHS's interior-point method.
    y0 = per_step_response(structure, strong_short, np.zeros(steps))
    h = impulse_columns(structure, strong_short, steps, delay) * force_max
    scale = np.abs(y0).max()
    n = steps - delay
    a_ub = np.block([[h, -np.ones((steps, 1))], [-h, -np.ones((steps, 1))]]) / scale
    res = linprog(np.r_[np.zeros(n), 1.0], A_ub=a_ub, b_ub=np.r_[-y0, y0] / scale,
                  bounds=[(-1, 1)] * n + [(0, None)], method="highs-ipm")
    assert res.status == 0
    optimum = res.fun
    assert 5.0 < bound.improvement_pct < bound.pre_arrival_limit_pct - 5.0  # the cap binds: a real LP
    np.testing.assert_allclose(bound.uncontrolled_peak, scale, rtol=1e-12)
    np.testing.assert_allclose(bound.peak_displacement, optimum, rtol=1e-7)
    assert bound.lower_bound <= optimum * (1 + 1e-7)
    assert 0 <= bound.gap <= 1e-9 * bound.uncontrolled_peak


def test_lp_beats_every_plan_on_a_force_grid_and_its_lower_bound_holds(strong_short):
    structure = preset("paper_matched")
    steps, delay, force_max = 14, 4, 1000.0
    bound = B.clairvoyant_bound(structure, strong_short, delay_s=delay * CONTROL_DT, force_max=force_max,
                                episode_steps=steps)
    y0 = per_step_response(structure, strong_short, np.zeros(steps))
    h = impulse_columns(structure, strong_short, steps, delay)
    # Every plan with forces in {-F, 0, F} on the 10 free steps (3^10 plans).
    grid = np.array(list(itertools.product((-force_max, 0.0, force_max), repeat=steps - delay)))
    grid_peaks = np.abs(y0 + grid @ h.T).max(axis=1)
    assert bound.peak_displacement <= grid_peaks.min() * (1 + 1e-12)
    # No feasible plan, on the grid or random inside the box, goes below the certified lower bound.
    rng = np.random.default_rng(0)
    random_plans = rng.uniform(-force_max, force_max, size=(5000, steps - delay))
    random_peaks = np.abs(y0 + random_plans @ h.T).max(axis=1)
    assert min(grid_peaks.min(), random_peaks.min()) >= bound.lower_bound * (1 - 1e-12)


@pytest.mark.parametrize("name, steps, delay_s", [("paper_matched", 1500, 1.0), ("three_story", 400, 0.5)])
def test_plan_resimulates_to_the_claimed_peak(name, steps, delay_s):
    structure = preset(name)
    motion = default_motion()
    bound = B.clairvoyant_bound(structure, motion, delay_s=delay_s, episode_steps=steps)
    d = round(delay_s / CONTROL_DT)
    assert bound.delay_steps == d and bound.forces.shape == (steps,)
    assert np.all(bound.forces[:d] == 0.0)
    assert np.abs(bound.forces).max() <= 10e3 * (1 + 1e-12)
    y = per_step_response(structure, motion, bound.forces)
    np.testing.assert_allclose(np.abs(y).max(), bound.peak_displacement, rtol=1e-9)
    np.testing.assert_allclose(bound.displacement, y, rtol=0, atol=1e-9 * bound.uncontrolled_peak)
    y0 = per_step_response(structure, motion, np.zeros(steps))
    np.testing.assert_allclose(bound.uncontrolled_peak, np.abs(y0).max(), rtol=1e-9)
    np.testing.assert_allclose(bound.pre_arrival_peak, np.abs(y0[:d]).max(), rtol=1e-9)
    np.testing.assert_allclose(bound.improvement_pct, 100 * (1 - np.abs(y).max() / np.abs(y0).max()), atol=1e-7)
    assert bound.lower_bound <= bound.peak_displacement
    assert bound.gap <= 1e-9 * bound.uncontrolled_peak
    assert bound.improvement_pct > 20.0  # the plan does something


@pytest.mark.parametrize(
    "name, steps, delays_s, limit_reached",
    [
        # The SDOF plan reaches the pre-arrival limit at every delay > 0; the three-story one
        # (force at the first floor, roof monitored) stays short of it until the peak is pre-arrival.
        ("paper_matched", 800, (0.0, 0.2, 0.5, 1.0, 2.0, 4.0, 7.99, 8.0, 12.0), True),
        ("three_story", 400, (0.0, 0.5, 1.0, 2.0, 3.99, 4.0), False),
    ],
)
def test_bound_is_monotone_in_delay_zero_past_the_episode_and_meets_the_limit(name, steps, delays_s, limit_reached):
    structure = preset(name)
    bounds = [B.clairvoyant_bound(structure, default_motion(), delay_s=d, episode_steps=steps) for d in delays_s]
    improvement = np.array([b.improvement_pct for b in bounds])
    assert np.all(np.diff(improvement) <= 1e-7), improvement
    assert improvement[0] > 20.0
    reached = []
    for d, b in zip(delays_s, bounds):
        assert b.improvement_pct <= b.pre_arrival_limit_pct + 1e-7
        if b.reaches_pre_arrival_limit:
            assert abs(b.improvement_pct - b.pre_arrival_limit_pct) <= 1e-6
        reached.append(b.reaches_pre_arrival_limit)
        if round(d / CONTROL_DT) >= steps:
            assert b.improvement_pct == 0.0 and b.pre_arrival_limit_pct == 0.0
            assert np.all(b.forces == 0.0) and b.peak_displacement == b.uncontrolled_peak
    # Neither branch above is vacuous: at zero delay the limit (100 %) is out of reach, and at
    # some delay with a limit strictly between 1 % and 99.9 % the plan reaches it (or falls short).
    assert not reached[0]
    intermediate = [r for r, b in zip(reached, bounds) if 1.0 < b.pre_arrival_limit_pct < 99.9]
    assert intermediate and all(r == limit_reached for r in intermediate)


def test_pre_arrival_peak_ends_before_the_first_force_acts():
    # The force commanded at step 0 acts over step d and so changes the displacement at the end of
    # step d: the limit is the peak of steps 0 .. d-1. Test it where step d sets a new running peak.
    structure, motion, steps = preset("paper_matched"), default_motion(), 300
    y0 = np.abs(per_step_response(structure, motion, np.zeros(steps)))
    rising = [d for d in range(20, 250) if y0[d] > y0[:d].max()]
    assert len(rising) >= 3
    for d in rising[:: max(1, len(rising) // 3)][:3]:
        bound = B.clairvoyant_bound(structure, motion, delay_s=d * CONTROL_DT, episode_steps=steps)
        np.testing.assert_allclose(bound.pre_arrival_peak, y0[:d].max(), rtol=1e-9)
        assert bound.peak_displacement >= bound.pre_arrival_peak
        assert np.all(bound.forces[:d] == 0.0) and np.any(bound.forces[d:] != 0.0)


def test_clairvoyant_rejects_fractional_delays():
    with pytest.raises(ValueError, match="whole number of control steps"):
        B.clairvoyant_bound(preset("paper_matched"), default_motion(), delay_s=0.015, episode_steps=100)


def test_lucerne_6000_steps_is_exact_and_at_the_limit_at_5_s(lucerne):
    bound = B.clairvoyant_bound(preset("paper_matched"), lucerne, delay_s=5.0)
    assert bound.forces.shape == (6000,)
    assert bound.reaches_pre_arrival_limit
    assert abs(bound.improvement_pct - bound.pre_arrival_limit_pct) <= 1e-6
    assert bound.gap <= 1e-9 * bound.uncontrolled_peak
    assert bound.improvement_pct > 90.0  # a 5 s delay costs the clairvoyant plan little


# --------------------------------------------------------------------------------------
# The tuned LQR
# --------------------------------------------------------------------------------------

R_GRID = (1e-3, 1e-1, 10.0, 1e3, 1e5)


@pytest.fixture(scope="module")
def tuned_now():
    return B.tuned_lqr(preset("paper_matched"), default_motion(), delay_s=0.0, episode_steps=600, r_grid=R_GRID)


def test_tuned_gain_is_the_riccati_gain(tuned_now):
    structure = preset("paper_matched")
    bound = tuned_now
    assert bound.r_weight is not None and bound.r_weight in R_GRID
    k, m = structure.stiffness[0, 0], structure.mass[0, 0]
    q = np.diag([k * k, k * m])  # k_ref^2 (e_u e_u^T + e_v e_v^T / omega_1^2), k_ref = k for an SDOF
    model = discretise(structure, CONTROL_DT)
    b = model.gamma_f[:, None]
    r = np.array([[bound.r_weight]])
    p = scipy.linalg.solve_discrete_are(model.phi, b, q, r)
    expected = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ model.phi)[0]
    np.testing.assert_allclose(bound.gain, expected, rtol=1e-8)


def test_tuned_lqr_is_the_best_candidate(tuned_now):
    bound = tuned_now
    assert bound.table[0].r_weight is None and bound.table[0].improvement_pct == 0.0
    assert bound.improvement_pct == max(s.improvement_pct for s in bound.table)
    assert bound.improvement_pct > 30.0  # at zero delay the tuned LQR controls well
    # The grid walks up to a weight whose force is (almost) nothing.
    assert bound.table[-1].peak_force <= 1e-3 * 10e3
    # Held-out scoring reproduces the tuning-record score with the same weight.
    again = B.score_lqr(preset("paper_matched"), default_motion(), delay_s=0.0, r_weight=bound.r_weight,
                        episode_steps=600)
    assert again.improvement_pct == bound.improvement_pct
    np.testing.assert_array_equal(again.gain, bound.gain)


def test_tuned_lqr_is_never_below_zero_on_its_record_and_scores_held_out():
    structure = preset("paper_matched")
    bound = B.tuned_lqr(structure, default_motion(), delay_s=2.0, episode_steps=600, r_grid=R_GRID[:3])
    assert bound.improvement_pct >= 0.0
    assert bound.improvement_pct == max(s.improvement_pct for s in bound.table)
    assert bound.delay_steps == 200
    other = synthetic_motion(seed=7)
    held_out = B.score_lqr(structure, other, delay_s=2.0, r_weight=1.0, episode_steps=600)
    assert held_out.r_weight == 1.0 and held_out.peak_force > 0
    y0 = per_step_response(structure, other, np.zeros(600))
    np.testing.assert_allclose(held_out.uncontrolled_peak, np.abs(y0).max(), rtol=1e-9)
    nothing = B.score_lqr(structure, other, delay_s=2.0, r_weight=None, episode_steps=600)
    assert nothing.improvement_pct == 0.0 and nothing.peak_displacement == held_out.uncontrolled_peak


def test_delay_past_the_episode_gives_zero():
    structure = preset("paper_matched")
    tuned = B.tuned_lqr(structure, default_motion(), delay_s=6.0, episode_steps=500)
    assert tuned.improvement_pct == 0.0 and tuned.r_weight is None and tuned.gain is None
    clair = B.clairvoyant_bound(structure, default_motion(), delay_s=6.0, episode_steps=500)
    assert clair.improvement_pct == 0.0 and np.all(clair.forces == 0.0)


def test_the_old_name_still_works_and_warns_with_the_new_one():
    import jaxrl_delay as jd

    with pytest.warns(DeprecationWarning, match="tuned_lqr"):
        old = jd.causal_bound
    assert old is B.tuned_lqr is jd.tuned_lqr
    with pytest.warns(DeprecationWarning, match="TunedLQR"):
        assert B.CausalBound is B.TunedLQR


@pytest.mark.parametrize("name", ["paper_matched", "three_story"])
def test_physical_coordinates_fallback_gives_the_same_bound(name, monkeypatch):
    structure, steps = preset(name), 300
    modal = B.clairvoyant_bound(structure, default_motion(), delay_s=0.3, episode_steps=steps)
    monkeypatch.setattr(B, "_modal_coordinates", lambda phi, c: None)
    physical = B.clairvoyant_bound(structure, default_motion(), delay_s=0.3, episode_steps=steps)
    np.testing.assert_allclose(physical.peak_displacement, modal.peak_displacement, rtol=1e-8)
    assert max(physical.gap, modal.gap) <= 1e-9 * modal.uncontrolled_peak
