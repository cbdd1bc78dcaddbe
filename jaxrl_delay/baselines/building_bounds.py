"""The causal bound on a multi-device building: the full-state LQR with the exact predictor,
its weights tuned in hindsight on the record it is scored on.

:func:`jaxrl_delay.baselines.bounds.causal_bound` is this bound for one force on an SDOF or
shear structure; this module is its multi-device form, on a
:class:`~jaxrl_delay.physics.buildings.Building` and scored by the benchmark's criteria
(:mod:`jaxrl_delay.physics.criteria`). Units are SI throughout.

For each candidate design of :data:`CANDIDATES` (a force price r, a multiple of the design
rule's, and the kinds of response weighed: story drift ratios and absolute accelerations as the
LQG's rule, or drift ratios alone) the full-state LQR for the delay
(:func:`jaxrl_delay.baselines.lqg.make_lqr`: the commands in flight in its model, so its gain is
the delay-free gain on the exactly predicted state, ``tests/test_building_predicted.py``) is
simulated on the record in float64 (:func:`~jaxrl_delay.physics.building_response.simulate_building`),
each command clipped to its device's cap, and scored. The bound is the candidate with the
smallest ``criterion`` (default J1, the peak interstory drift ratio over the uncontrolled one),
"do nothing" (criterion 1) included, so the bound never exceeds 1.

It is *in-sample*: the weights are chosen on the very record and intensity they are scored on,
knowing its outcome, which no causal controller can. It is therefore optimistic for a linear
controller with the exact model and full state; a learner on sensors, trained on other motions,
that matches it is doing as well as hindsight-tuned linear control. It is not a bound on every
causal controller (a nonlinear law can beat a tuned LQR), and it is not the clairvoyant bound,
which would need the record in advance (:mod:`jaxrl_delay.baselines.bounds` has that LP for one
force; it is not built for several devices).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from ..physics.building_response import Sensors, simulate_building
from ..physics.buildings import Building
from ..physics.criteria import BuildingResponse
from ..physics.ground_motion import GroundMotion
from .lqg import LQGDesign, make_lqr

__all__ = ["Candidate", "CANDIDATES", "BuildingCausalBound", "causal_bound"]


@dataclasses.dataclass(frozen=True)
class Candidate:
    """One tuned design: ``r_factor`` times the design rule's force price r [-]; ``drift_only``
    weighs the story drift ratios alone (acceleration weight 0) instead of the rule's mix."""

    r_factor: float
    drift_only: bool = False

    def __post_init__(self):
        if not (np.isfinite(self.r_factor) and self.r_factor > 0):
            raise ValueError(f"Candidate.r_factor: must be a positive multiple of r, got {self.r_factor!r}")

    def design(self, rule: LQGDesign) -> LQGDesign:
        if rule.r_weight is None:
            raise ValueError("causal_bound: the design rule's r_weight must be resolved (choose_r_weight)")
        return dataclasses.replace(rule, r_weight=self.r_factor * rule.r_weight,
                                   acceleration_weight=0.0 if self.drift_only else rule.acceleration_weight)

    @property
    def label(self) -> str:
        return f"r x{self.r_factor:g}{', drift only' if self.drift_only else ''}"


R_FACTORS = (0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0)  # half-decades either side of the rule's r
CANDIDATES = tuple(Candidate(f, drift_only) for drift_only in (False, True) for f in R_FACTORS)


@dataclasses.dataclass(frozen=True)
class BuildingCausalBound:
    """The tuned candidate on one record: its response (None for "do nothing"), its criteria, which
    candidate (None: do nothing) and every candidate's criterion value, in ``CANDIDATES`` order
    (NaN for a candidate whose Riccati equation SciPy cannot solve: it is left out, see
    :func:`causal_bound`)."""

    response: BuildingResponse | None
    scores: dict
    candidate: Candidate | None
    tried: tuple[float, ...]


def causal_bound(
    building: Building,
    motion: GroundMotion,
    rule: LQGDesign,
    score: Callable[[BuildingResponse], dict],
    control_dt: float = 0.01,
    delay_steps: int = 0,
    actuator_lag_s: float | None = None,
    candidates: Sequence[Candidate] = CANDIDATES,
    criterion: str = "J1",
    nothing: dict | None = None,
) -> BuildingCausalBound:
    """The hindsight-tuned full-state LQR on ``motion`` (module docstring).

    ``rule``: the design rule with its force price resolved (the LQG rows' design). ``score``: the
    caller's criteria of a response (it trims and normalises, so the bound is scored exactly as the
    rows beside it). ``nothing``: the criteria of doing nothing (the uncontrolled building), which
    wins unless a candidate's ``criterion`` is below it; None leaves it out.

    A candidate whose discrete Riccati equation ``scipy.linalg.solve_discrete_are`` cannot solve
    (it happens for the largest force prices with drift weights alone at 50 ms on the 9- and
    20-story: an ill-conditioned pencil) is left out, its value NaN; the bound is then over the
    others. If every candidate fails and ``nothing`` is None, it raises."""
    if not candidates:
        raise ValueError("causal_bound: candidates is empty")
    best = BuildingCausalBound(None, nothing, None, ()) if nothing is not None else None
    tried = []
    for candidate in candidates:
        try:
            controller = make_lqr(building, control_dt, delay_steps, candidate.design(rule))
        except (ValueError, np.linalg.LinAlgError) as err:
            if "Riccati" not in str(err) and "Schur" not in str(err) and "ill-conditioned" not in str(err):
                raise
            tried.append(float("nan"))
            continue
        response = simulate_building(building, motion, controller, control_dt, delay_steps, actuator_lag_s,
                                     Sensors.full_state())
        scores = score(response)
        value = float(scores[criterion])
        if not np.isfinite(value):
            raise ValueError(f"causal_bound: candidate {candidate.label} gives {criterion} = {value}")
        tried.append(value)
        if best is None or value < float(best.scores[criterion]):
            best = BuildingCausalBound(response, scores, candidate, ())
    if best is None:
        raise ValueError(f"causal_bound: no candidate's Riccati equation could be solved at delay {delay_steps}")
    return dataclasses.replace(best, tried=tuple(tried))
