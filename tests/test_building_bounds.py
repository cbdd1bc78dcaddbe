"""The hindsight LQR on a building (:mod:`jaxrl_delay.baselines.building_bounds`): the smallest J1
over its candidates and doing nothing, chosen per record, each candidate the full-state LQR of
:func:`jaxrl_delay.baselines.lqg.make_lqr`; in a run (``eval.bounds=true``) it sits beside the
LQG and full-state LQR rows and is never above either's design, nor above 1."""

from __future__ import annotations

import re

import numpy as np
import pytest

from conftest import require_records, run_in_folder
from jaxrl_delay.baselines.building_bounds import CANDIDATES, Candidate, hindsight_lqr
from jaxrl_delay.baselines.lqg import make_lqr
from jaxrl_delay.physics.building_response import Sensors, simulate_building
from jaxrl_delay.physics.buildings import benchmark_building
from jaxrl_delay.physics.criteria import criteria
from jaxrl_delay.physics.ground_motion import GroundMotion
from jaxrl_delay.run.building_experiment import lqg_design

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
    again = simulate_building(BUILDING, motion(), make_lqr(BUILDING, DT, delay_steps, bound.candidate.design(RULE)),
                              DT, delay_steps, None, Sensors.full_state())
    assert scorer(uncontrolled)(again)["J1"] == bound.scores["J1"]
    # The rule's own design is a candidate, so the bound is never above it.
    rule = simulate_building(BUILDING, motion(), make_lqr(BUILDING, DT, delay_steps, RULE), DT, delay_steps, None,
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
    from jaxrl_delay.baselines import building_bounds

    def make_lqr_failing_at_high_r(building, dt, delay, design):
        if design.r_weight > 5 * RULE.r_weight:
            raise ValueError("Reordering of (A, B) failed: the problem is very ill-conditioned.")
        return make_lqr(building, dt, delay, design)

    monkeypatch.setattr(building_bounds, "make_lqr", make_lqr_failing_at_high_r)
    bound = hindsight_lqr(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 2,
                          candidates=[Candidate(1.0), Candidate(10.0)], extend=False)
    assert np.isnan(bound.tried[1]) and bound.candidate == Candidate(1.0) and bound.scores["J1"] == bound.tried[0]
    with pytest.raises(ValueError, match="no candidate's Riccati equation"):
        hindsight_lqr(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 2, candidates=[Candidate(10.0)])
    monkeypatch.setattr(building_bounds, "make_lqr", lambda *a: (_ for _ in ()).throw(ValueError("design.q: bad")))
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
                         "env.intensities=[[1.0]]", "train.episodes=2", "grid.seeds=[0]"])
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
    from jaxrl_delay.physics.buildings import Building

    k1, k2, c1, c2 = 4.0e6, 3.0e6, 8.0e3, 6.0e3
    return Building(mass=np.diag([2.0e3, 1.5e3]), stiffness=np.array([[k1 + k2, -k2], [-k2, k2]]),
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
    from jaxrl_delay.baselines.building_bounds import clairvoyant_bound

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
    from jaxrl_delay.baselines.building_bounds import clairvoyant_bound
    from jaxrl_delay.physics.buildings import Building

    one = Building(mass=np.diag([2000.0]), stiffness=np.array([[7.9e6]]), damping=np.array([[2.5e4]]),
                   influence=np.ones(1), devices=np.array([[1.0]]), force_caps=np.array([5e3]),
                   story_heights=np.array([3.0]), name="one")
    shaking = short_motion(4.0)
    for delay_steps in (0, 3):
        ours = clairvoyant_bound(one, shaking, DT, delay_steps)
        sdof = bounds.clairvoyant_bound(one.structure(), shaking, delay_s=delay_steps * DT, force_max=5e3,
                                        control_dt=DT, episode_steps=len(ours.forces) - 1)
        assert ours.j1 == pytest.approx(1 - sdof.improvement_pct / 100, rel=1e-9)


def test_the_clairvoyant_bound_is_below_the_hindsight_lqr_and_a_too_long_delay_gives_one():
    from jaxrl_delay.baselines.building_bounds import clairvoyant_bound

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
    from jaxrl_delay.baselines import building_bounds

    with pytest.warns(DeprecationWarning, match="hindsight_lqr"):
        assert building_bounds.causal_bound is hindsight_lqr
    with pytest.warns(DeprecationWarning, match="BuildingHindsightLQR"):
        assert building_bounds.BuildingCausalBound is building_bounds.BuildingHindsightLQR
