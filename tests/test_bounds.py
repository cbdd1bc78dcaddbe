"""The bounds of jaxrl_delay.baselines.bounds: the clairvoyant LP bound, the tuned LQR (a baseline), the
hindsight LQR of a multi-device plant (a selection in hindsight) and the plant's clairvoyant drift
bound. Every independent reference is built from the open-loop simulation at the record's own
samples, a dense LP built from scipy.signal's model, or the SDOF bound on a one-story plant."""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import linprog

from conftest import require_records, run_in_folder
from jaxrl_delay.baselines import bounds as B
from jaxrl_delay.baselines.bounds import CANDIDATES, Candidate, hindsight_lqr
from jaxrl_delay.baselines.lqg import make_full_state_lqr
from jaxrl_delay.physics.criteria import criteria
from jaxrl_delay.physics.ground_motion import (
    GroundMotion,
    default_motion,
    synthetic_motion,
)
from jaxrl_delay.physics.presets import benchmark_building, preset
from jaxrl_delay.physics.response import discretise, simulate, simulate_building
from jaxrl_delay.physics.sensors import Sensors
from jaxrl_delay.run.benchmark_criteria import lqg_design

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
    b = model.gamma_f  # (2n, 1): one device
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


DT = 0.01  # s
BUILDING = benchmark_building("ohtori_3story")
RULE = lqg_design(BUILDING, DT)


def motion():
    t = np.arange(0, 8.0 + 1e-9, 0.005)
    return GroundMotion(dt=0.005, acceleration=4.0 * np.sin(2 * np.pi * 0.99 * t) * np.exp(-0.4 * t), name="pulse")


def scorer(uncontrolled):
    return lambda response: criteria(response, uncontrolled, np.diag(BUILDING.mass), BUILDING.story_heights,
                                     2 * BUILDING.n_floors)


@pytest.fixture(scope="module")
def uncontrolled():
    return simulate_building(BUILDING, motion(), None, DT)


@pytest.mark.parametrize("delay_steps", [0, 2])
def test_the_selection_is_the_best_candidate_and_that_candidate_re_simulated(uncontrolled, delay_steps):
    candidates = [Candidate(0.1), Candidate(1.0), Candidate(1.0, drift_only=True), Candidate(10.0)]
    bound = hindsight_lqr(BUILDING, motion(), RULE, scorer(uncontrolled), DT, delay_steps, candidates=candidates,
                          extend=False)
    assert len(bound.tried) == len(candidates) and bound.scores["J1"] == min(bound.tried)
    assert len(set(bound.tried)) == len(candidates)  # the candidates differ, so the tuning chooses
    again = simulate_building(BUILDING, motion(), make_full_state_lqr(BUILDING, DT, delay_steps, bound.candidate.design(RULE)),
                              DT, delay_steps, None, Sensors.full_state())
    assert scorer(uncontrolled)(again)["J1"] == bound.scores["J1"]
    # The rule's own design is a candidate, so the bound is never above it.
    rule = simulate_building(BUILDING, motion(), make_full_state_lqr(BUILDING, DT, delay_steps, RULE), DT, delay_steps, None,
                             Sensors.full_state())
    assert bound.scores["J1"] <= scorer(uncontrolled)(rule)["J1"]
    assert bound.scores["J1"] < 0.9  # full state, exact model: it controls this pulse


def test_doing_nothing_is_a_candidate(uncontrolled):
    nothing = scorer(uncontrolled)(uncontrolled)
    assert nothing["J1"] == 1.0 and nothing["J11"] == 0.0
    candidates = [Candidate(0.03)]
    on_drift = hindsight_lqr(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 2, candidates=candidates,
                             nothing=nothing, extend=False)
    assert on_drift.candidate == candidates[0] and on_drift.scores["J1"] == on_drift.tried[0] < 1.0
    # On the peak force (J11) every controller is above doing nothing's 0.
    on_force = hindsight_lqr(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 2, candidates=candidates,
                             criterion="J11", nothing=nothing)
    assert on_force.tried[0] > 0 and on_force.candidate is None and on_force.response is None
    assert on_force.scores == nothing


def test_a_best_price_at_the_grid_edge_is_extended_until_it_stops_improving(uncontrolled):
    given = [Candidate(3.0), Candidate(10.0)]
    bound = hindsight_lqr(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 0, candidates=given)
    assert bound.tried[0] < bound.tried[1]  # the cheaper given price wins: the edge, so the search goes on
    extension = bound.candidates[len(given):]
    assert bound.candidates[:len(given)] == tuple(given) and extension and len(bound.tried) == len(bound.candidates)
    factors = [given[0].r_factor] + [c.r_factor for c in extension]
    assert np.allclose(np.diff(np.log10(factors)), -0.5, atol=2e-3) and not any(c.drift_only for c in extension)
    values = bound.tried[:1] + bound.tried[len(given):]
    assert all(b < a for a, b in zip(values[:-2], values[1:-1]))  # it improved at every step but the last,
    assert values[-1] >= values[-2] or extension[-1].r_factor < 2e-6  # which stopped it (or the floor did)
    assert bound.scores["J1"] == min(bound.tried) < bound.tried[0]
    assert hindsight_lqr(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 0, candidates=given[1:],
                         extend=False).candidates == tuple(given[1:])


def test_a_candidate_whose_riccati_equation_fails_is_left_out(uncontrolled, monkeypatch):
    from jaxrl_delay.baselines import bounds as building_bounds

    def make_lqr_failing_at_high_r(building, dt, delay, design):
        if design.r_weight > 5 * RULE.r_weight:
            raise ValueError("Reordering of (A, B) failed: the problem is very ill-conditioned.")
        return make_full_state_lqr(building, dt, delay, design)

    monkeypatch.setattr(building_bounds, "make_full_state_lqr", make_lqr_failing_at_high_r)
    bound = hindsight_lqr(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 2,
                          candidates=[Candidate(1.0), Candidate(10.0)], extend=False)
    assert np.isnan(bound.tried[1]) and bound.candidate == Candidate(1.0) and bound.scores["J1"] == bound.tried[0]
    with pytest.raises(ValueError, match="no candidate's Riccati equation"):
        hindsight_lqr(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 2, candidates=[Candidate(10.0)])
    failing = lambda *a: (_ for _ in ()).throw(ValueError("design.q: bad"))  # noqa: E731
    monkeypatch.setattr(building_bounds, "make_full_state_lqr", failing)
    with pytest.raises(ValueError, match="design.q"):  # any other error is not swallowed
        hindsight_lqr(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 2, candidates=[Candidate(1.0)])


def test_candidates_are_checked():
    with pytest.raises(ValueError, match="r_factor"):
        Candidate(0.0)
    with pytest.raises(ValueError, match="candidates is empty"):
        hindsight_lqr(BUILDING, motion(), RULE, lambda r: {"J1": 1.0}, candidates=[])
    assert len(set(CANDIDATES)) == len(CANDIDATES) and Candidate(1.0) in CANDIDATES


@pytest.mark.slow
def test_a_run_with_bounds_writes_the_hindsight_lqr_rows(hydra_compose, tmp_path):
    require_records()
    cfg = hydra_compose(["experiment=benchmark_3story", "eval.bounds=true", "env.records=[El Centro]",
                         "env.intensities=[[1.0]]", "train.slots=2", "grid.seeds=[0]"])
    results = run_in_folder(cfg, tmp_path)
    baselines = results["criteria"]["baselines"]
    for delay in ("0.0", "0.02"):
        (bound,), (design,) = baselines["lqr_hindsight"][delay], baselines["lqr_hindsight_design"][delay]
        (lqr,) = baselines["lqr_full_state"][delay]
        assert bound["J1"] <= min(lqr["J1"], 1.0)
        # a grid design, or one of its extension below the grid (r x0.00949, ...)
        assert design == "nothing" or re.fullmatch(r"r x[0-9.e+-]+(, drift only)?", design)
        assert len(baselines["drift_profile"]["lqr_hindsight"][delay][0]) == BUILDING.n_floors
        assert max(baselines["drift_profile"]["lqr_hindsight"][delay][0]) == pytest.approx(
            bound["J1"] * max(results["criteria"]["drift_profile"]["uncontrolled"][0]), rel=1e-9)
    md = (tmp_path / "run" / "results.md").read_text()
    assert "LQR in hindsight" in md and "not a controller" in md
    from jaxrl_delay.run.results_table import read

    frame = read(tmp_path / "run" / "results.csv")
    assert set(frame.loc[frame["method"] == "lqr_hindsight", "delay"]) == {0.0, 0.02}


# ----------------------------------------------------------------------------- the clairvoyant bound


def two_story():
    from jaxrl_delay.physics.plant import Plant

    k1, k2, c1, c2 = 4.0e6, 3.0e6, 8.0e3, 6.0e3
    return Plant(mass=np.diag([2.0e3, 1.5e3]), stiffness=np.array([[k1 + k2, -k2], [-k2, k2]]),
                    damping=np.array([[c1 + c2, -c2], [-c2, c2]]), influence=np.ones(2),
                    devices=np.array([[1.0, -1.0], [0.0, 1.0]]), force_caps=np.array([4.0e3, 3.0e3]),
                    story_heights=np.array([3.5, 3.0]), name="two_story")


def short_motion(seconds=1.5):
    t = np.arange(0, seconds + 1e-9, 0.005)
    return GroundMotion(dt=0.005, acceleration=3.0 * np.sin(2 * np.pi * 2.5 * t) * np.minimum(t, 0.5), name="short")


def dense_lp_peak(building, motion, delay_steps):
    """The same optimum from scratch: the drift ratios' impulse responses to each device from
    scipy.signal's zero-order-hold model, a dense LP over the plan alone (no states), HiGHS."""
    from scipy.optimize import linprog
    from scipy.signal import cont2discrete

    a, b, _ = building.state_space()
    n = building.n_floors
    c = np.hstack([building.interstory_drift_matrix() / building.story_heights[:, None], np.zeros((n, n))])
    phi, gamma, *_ = cont2discrete((a, b, c, np.zeros((n, b.shape[1]))), DT, method="zoh")
    unc = simulate_building(building, motion, None, DT)
    y_unc = (np.diff(unc.displacement, axis=1, prepend=0.0) / building.story_heights)[1:]  # samples 1..T-1
    steps, n_dev = y_unc.shape[0], b.shape[1]
    markov = [c @ gamma]
    for _ in range(steps - 1):
        markov.append(c @ np.linalg.matrix_power(phi, len(markov)) @ gamma)
    h = np.zeros((steps, n, steps, n_dev))  # y at sample t+1 from the force over step j <= t
    for t in range(steps):
        for j in range(t + 1):
            h[t, :, j, :] = markov[t - j]
    # Scaled (forces by their caps, drift ratios by the uncontrolled peak): HiGHS's tolerances are absolute.
    unc_peak = float(np.abs(y_unc).max())
    h = h.reshape(steps * n, steps * n_dev) * np.tile(building.force_caps, steps) / unc_peak
    y = y_unc.ravel() / unc_peak
    bounds = [(0.0, 0.0) if j // n_dev < delay_steps else (-1.0, 1.0) for j in range(h.shape[1])] + [(0, None)]
    ones = -np.ones((h.shape[0], 1))
    res = linprog(np.r_[np.zeros(h.shape[1]), 1.0], A_ub=np.block([[h, ones], [-h, ones]]), b_ub=np.r_[-y, y],
                  bounds=bounds, method="highs", options={"primal_feasibility_tolerance": 1e-10})
    assert res.status == 0
    return res.fun * unc_peak, unc_peak


@pytest.mark.parametrize("delay_steps", [0, 4])
def test_the_clairvoyant_plan_is_the_dense_lps_optimum_and_is_certified(delay_steps):
    from jaxrl_delay.baselines.bounds import clairvoyant_drift_bound as clairvoyant_bound

    building, shaking = two_story(), short_motion()
    bound = clairvoyant_bound(building, shaking, DT, delay_steps)
    peak, unc_peak = dense_lp_peak(building, shaking, delay_steps)
    assert bound.j1 == pytest.approx(peak / unc_peak, rel=1e-6)
    assert 0 <= bound.gap < 1e-7 and bound.lower_bound_j1 <= bound.j1 < 1.0
    assert np.all(bound.forces[:delay_steps] == 0) and np.all(np.abs(bound.forces) <= building.force_caps * (1 + 1e-12))
    drift = np.diff(bound.response.displacement, axis=1, prepend=0.0) / building.story_heights
    assert float(np.abs(drift).max()) / unc_peak == pytest.approx(bound.j1, rel=1e-12)


def test_one_story_the_clairvoyant_bound_is_the_sdof_one():
    """A one-story building with one device is the SDOF of :mod:`jaxrl_delay.baselines.bounds`,
    whose LP is checked there against a dense LP and a force grid."""
    from jaxrl_delay.baselines import bounds
    from jaxrl_delay.baselines.bounds import clairvoyant_drift_bound as clairvoyant_bound
    from jaxrl_delay.physics.plant import Plant

    one = Plant(mass=np.diag([2000.0]), stiffness=np.array([[7.9e6]]), damping=np.array([[2.5e4]]),
                   influence=np.ones(1), devices=np.array([[1.0]]), force_caps=np.array([5e3]),
                   story_heights=np.array([3.0]), name="one")
    shaking = short_motion(4.0)
    for delay_steps in (0, 3):
        ours = clairvoyant_bound(one, shaking, DT, delay_steps)
        sdof = bounds.clairvoyant_bound(one, shaking, delay_s=delay_steps * DT, force_max=5e3,
                                        control_dt=DT, episode_steps=len(ours.forces) - 1)
        assert ours.j1 == pytest.approx(1 - sdof.improvement_pct / 100, rel=1e-9)


def test_the_clairvoyant_bound_is_below_the_hindsight_lqr_and_a_too_long_delay_gives_one():
    from jaxrl_delay.baselines.bounds import clairvoyant_drift_bound as clairvoyant_bound

    building, shaking = two_story(), short_motion()
    unc = simulate_building(building, shaking, None, DT)
    score = lambda r: criteria(r, unc, np.diag(building.mass), building.story_heights, 4)
    rule = lqg_design(building, DT)
    for delay_steps in (0, 4):
        chosen = hindsight_lqr(building, shaking, rule, score, DT, delay_steps, candidates=[Candidate(1.0)])
        assert clairvoyant_bound(building, shaking, DT, delay_steps).j1 <= chosen.scores["J1"]
    late = clairvoyant_bound(building, shaking, DT, 10_000)
    assert late.j1 == pytest.approx(1.0, abs=1e-12) and late.status.startswith("no LP needed") and not late.forces.any()
    with pytest.raises(ValueError, match="delay_steps"):
        clairvoyant_bound(building, shaking, DT, -1)


def test_the_old_names_still_work_and_warn_with_the_new_ones():
    from jaxrl_delay.baselines import bounds as building_bounds

    with pytest.warns(DeprecationWarning, match="BuildingHindsightLQR"):
        assert building_bounds.BuildingCausalBound is building_bounds.BuildingHindsightLQR
