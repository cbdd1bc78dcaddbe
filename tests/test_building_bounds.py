"""The causal bound on a building (:mod:`jaxrl_delay.baselines.building_bounds`): the smallest J1
over its candidates and doing nothing, each candidate the full-state LQR of
:func:`jaxrl_delay.baselines.lqg.make_lqr`; in a run (``eval.bounds=true``) it sits beside the
LQG and full-state LQR rows and is never above either's design, nor above 1."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import require_records, run_in_folder
from jaxrl_delay.baselines.building_bounds import CANDIDATES, Candidate, causal_bound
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
def test_the_bound_is_the_best_candidate_and_that_candidate_re_simulated(uncontrolled, delay_steps):
    candidates = [Candidate(0.1), Candidate(1.0), Candidate(1.0, drift_only=True), Candidate(10.0)]
    bound = causal_bound(BUILDING, motion(), RULE, scorer(uncontrolled), DT, delay_steps, candidates=candidates)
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
    on_drift = causal_bound(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 2, candidates=candidates,
                            nothing=nothing)
    assert on_drift.candidate == candidates[0] and on_drift.scores["J1"] == on_drift.tried[0] < 1.0
    # On the peak force (J11) every controller is above doing nothing's 0.
    on_force = causal_bound(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 2, candidates=candidates,
                            criterion="J11", nothing=nothing)
    assert on_force.tried[0] > 0 and on_force.candidate is None and on_force.response is None
    assert on_force.scores == nothing


def test_a_candidate_whose_riccati_equation_fails_is_left_out(uncontrolled, monkeypatch):
    from jaxrl_delay.baselines import building_bounds

    def make_lqr_failing_at_high_r(building, dt, delay, design):
        if design.r_weight > 5 * RULE.r_weight:
            raise ValueError("Reordering of (A, B) failed: the problem is very ill-conditioned.")
        return make_lqr(building, dt, delay, design)

    monkeypatch.setattr(building_bounds, "make_lqr", make_lqr_failing_at_high_r)
    bound = causal_bound(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 2,
                         candidates=[Candidate(1.0), Candidate(10.0)])
    assert np.isnan(bound.tried[1]) and bound.candidate == Candidate(1.0) and bound.scores["J1"] == bound.tried[0]
    with pytest.raises(ValueError, match="no candidate's Riccati equation"):
        causal_bound(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 2, candidates=[Candidate(10.0)])
    monkeypatch.setattr(building_bounds, "make_lqr", lambda *a: (_ for _ in ()).throw(ValueError("design.q: bad")))
    with pytest.raises(ValueError, match="design.q"):  # any other error is not swallowed
        causal_bound(BUILDING, motion(), RULE, scorer(uncontrolled), DT, 2, candidates=[Candidate(1.0)])


def test_candidates_are_checked():
    with pytest.raises(ValueError, match="r_factor"):
        Candidate(0.0)
    with pytest.raises(ValueError, match="candidates is empty"):
        causal_bound(BUILDING, motion(), RULE, lambda r: {"J1": 1.0}, candidates=[])
    assert len(set(CANDIDATES)) == len(CANDIDATES) and Candidate(1.0) in CANDIDATES


@pytest.mark.slow
def test_a_run_with_bounds_writes_the_causal_bound_rows(hydra_compose, tmp_path):
    require_records()
    cfg = hydra_compose(["experiment=benchmark_3story", "eval.bounds=true", "env.records=[El Centro]",
                         "env.intensities=[[1.0]]", "train.episodes=2", "grid.seeds=[0]"])
    results = run_in_folder(cfg, tmp_path)
    baselines = results["criteria"]["baselines"]
    for delay in ("0.0", "0.02"):
        (bound,), (design,) = baselines["causal_bound"][delay], baselines["causal_bound_design"][delay]
        (lqr,) = baselines["lqr_full_state"][delay]
        assert bound["J1"] <= min(lqr["J1"], 1.0)
        assert design == "nothing" or design in {c.label for c in CANDIDATES}
        assert len(baselines["drift_profile"]["causal_bound"][delay][0]) == BUILDING.n_floors
        assert max(baselines["drift_profile"]["causal_bound"][delay][0]) == pytest.approx(
            bound["J1"] * max(results["criteria"]["drift_profile"]["uncontrolled"][0]), rel=1e-9)
    md = (tmp_path / "run" / "results.md").read_text()
    assert "causal bound" in md
    from jaxrl_delay.run.results_table import read

    frame = read(tmp_path / "run" / "results.csv")
    assert set(frame.loc[frame["method"] == "causal_bound", "delay"]) == {0.0, 0.02}
