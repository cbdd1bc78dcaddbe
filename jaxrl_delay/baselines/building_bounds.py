"""The hindsight LQR on a multi-device building, and the building's clairvoyant bound.

The hindsight LQR is an optimistic per-record selection in hindsight, not a controller: for each
record it picks, among the full-state LQRs with the exact predictor of :data:`CANDIDATES` (14 designs
or more), the one that does best on that very record and intensity, knowing its outcome.
:func:`jaxrl_delay.baselines.bounds.tuned_lqr` is the SDOF or shear-structure LQR tuned on a
training record; this module's :func:`hindsight_lqr` is the multi-device form chosen per record
instead, on a :class:`~jaxrl_delay.physics.buildings.Building` and scored by the benchmark's
criteria (:mod:`jaxrl_delay.physics.criteria`). Units are SI throughout.

For each candidate design (a force price r, a multiple of the design rule's, and the kinds of
response weighed: story drift ratios and absolute accelerations as the LQG's rule, or drift ratios
alone) the full-state LQR for the delay (:func:`jaxrl_delay.baselines.lqg.make_lqr`: the commands in
flight in its model, so its gain is the delay-free gain on the exactly predicted state,
``tests/test_building_predicted.py``) is simulated on the record in float64
(:func:`~jaxrl_delay.physics.building_response.simulate_building`), each command clipped to its
device's cap, and scored. The selection is the candidate with the smallest ``criterion`` (default
J1, the peak interstory drift ratio over the uncontrolled one), "do nothing" (criterion 1)
included, so it never exceeds 1.

It is *in-sample*: the weights are chosen on the very record and intensity they are scored on,
knowing its outcome, which no causal controller can. No single controller plays it across records
(the chosen design changes from record to record), so it is an optimistic reference for linear
control with the exact model and full state, not a bound: a nonlinear law can beat a tuned LQR,
and a learner below it does not show that a controller could do better on that record. It is not the
clairvoyant bound, which needs the record in advance: :func:`clairvoyant_bound` below.

The clairvoyant bound on a building is the best force plan for a record known in advance: within
each device's cap, zero until the delay has passed, minimising the peak interstory drift ratio
(J1's numerator) over every story and control sample. It is the linear programme of
:func:`jaxrl_delay.baselines.bounds.clairvoyant_bound` with a force vector per step and a row per
story; its plan is re-simulated with :func:`~jaxrl_delay.physics.building_response.simulate_building`
and certified by the duals. Checked against a dense LP built from scipy.signal's model and
against the SDOF bound on a one-story building (``tests/test_building_bounds.py``). Its size grows
with states x devices x steps, so it is practical on the smaller buildings only (see its docstring).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from ..physics.building_response import Sensors, control_step_model, simulate_building, substeps_for
from ..physics.buildings import Building
from ..physics.criteria import BuildingResponse, story_drift_ratio_peaks
from ..physics.ground_motion import GroundMotion
from ..renamed import module_getattr
from .bounds import _modal_coordinates
from .lqg import LQGDesign, make_lqr

__all__ = ["Candidate", "CANDIDATES", "BuildingHindsightLQR", "BuildingClairvoyantBound", "hindsight_lqr",
           "clairvoyant_bound"]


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
            raise ValueError("hindsight_lqr: the design rule's r_weight must be resolved (choose_r_weight)")
        return dataclasses.replace(rule, r_weight=self.r_factor * rule.r_weight,
                                   acceleration_weight=0.0 if self.drift_only else rule.acceleration_weight)

    @property
    def label(self) -> str:
        return f"r x{self.r_factor:g}{', drift only' if self.drift_only else ''}"


R_FACTORS = (0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0)  # half-decades either side of the rule's r
CANDIDATES = tuple(Candidate(f, drift_only) for drift_only in (False, True) for f in R_FACTORS)


@dataclasses.dataclass(frozen=True)
class BuildingHindsightLQR:
    """The candidate chosen in hindsight on one record: its response (None for "do nothing"), its criteria, which
    candidate (None: do nothing), every candidate tried (the given ones, then any extension below
    them) and its criterion value, NaN for a candidate whose Riccati equation SciPy cannot solve
    (left out, see :func:`hindsight_lqr`)."""

    response: BuildingResponse | None
    scores: dict
    candidate: Candidate | None
    tried: tuple[float, ...]
    candidates: tuple[Candidate, ...] = ()


SMALLEST_R_FACTOR = 1e-6  # the extension below the grid stops here


def hindsight_lqr(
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
    extend: bool = True,
) -> BuildingHindsightLQR:
    """The full-state LQR chosen in hindsight on ``motion`` (module docstring): a selection, not a controller.

    ``rule``: the design rule with its force price resolved (the LQG rows' design). ``score``: the
    caller's criteria of a response (it trims and normalises, so the selection is scored exactly as the
    rows beside it). ``nothing``: the criteria of doing nothing (the uncontrolled building), which
    wins unless a candidate's ``criterion`` is below it; None leaves it out.

    ``extend``: when the best candidate has the smallest force price of its weighting, cheaper
    prices are tried, a half-decade at a time, while each improves on the last, down to
    :data:`SMALLEST_R_FACTOR` (with every force clipped to its cap, a cheaper force can go on
    helping: on the four buildings the best price lies between 3e-6 r and 0.03 r, record by record).

    A candidate whose discrete Riccati equation ``scipy.linalg.solve_discrete_are`` cannot solve
    (it happens for the largest force prices with drift weights alone at 50 ms on the 9- and
    20-story: an ill-conditioned pencil) is left out, its value NaN; the selection is then over the
    others. If every candidate fails and ``nothing`` is None, it raises."""
    if not candidates:
        raise ValueError("hindsight_lqr: candidates is empty")
    best = BuildingHindsightLQR(None, nothing, None, ()) if nothing is not None else None
    tried, order = [], []

    def attempt(candidate: Candidate) -> float:
        nonlocal best
        order.append(candidate)
        try:
            controller = make_lqr(building, control_dt, delay_steps, candidate.design(rule))
        except (ValueError, np.linalg.LinAlgError) as err:
            if "Riccati" not in str(err) and "Schur" not in str(err) and "ill-conditioned" not in str(err):
                raise
            tried.append(float("nan"))
            return float("nan")
        response = simulate_building(building, motion, controller, control_dt, delay_steps, actuator_lag_s,
                                     Sensors.full_state())
        scores = score(response)
        value = float(scores[criterion])
        if not np.isfinite(value):
            raise ValueError(f"hindsight_lqr: candidate {candidate.label} gives {criterion} = {value}")
        tried.append(value)
        if best is None or value < float(best.scores[criterion]):
            best = BuildingHindsightLQR(response, scores, candidate, ())
        return value

    for candidate in candidates:
        attempt(candidate)
    if extend and best is not None and best.candidate is not None:
        edge = best.candidate
        if edge.r_factor == min(c.r_factor for c in candidates if c.drift_only == edge.drift_only):
            last = float(best.scores[criterion])
            factor = edge.r_factor / np.sqrt(10.0)
            while factor >= SMALLEST_R_FACTOR * (1 - 1e-9):
                value = attempt(Candidate(float(f"{factor:.3g}"), edge.drift_only))
                if not value < last:
                    break
                last, factor = value, factor / np.sqrt(10.0)
    if best is None:
        raise ValueError(f"hindsight_lqr: no candidate's Riccati equation could be solved at delay {delay_steps}")
    return dataclasses.replace(best, tried=tuple(tried), candidates=tuple(order))


# --------------------------------------------------------------------------------------
# The clairvoyant bound
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class BuildingClairvoyantBound:
    """The best force plan for a record known in advance, on the peak interstory drift ratio.

    Attributes:
        j1: the plan's peak interstory drift ratio over the uncontrolled one [-], re-simulated in
            float64 with :func:`~jaxrl_delay.physics.building_response.simulate_building` (not the
            LP's objective).
        lower_bound_j1: a certified lower bound on the optimal J1 (the LP's duals, or the
            pre-arrival limit), independent of HiGHS's tolerances.
        pre_arrival_j1: the uncontrolled peak before the first force arrives, over the whole peak:
            no plan does better.
        forces: (T, n_devices) the force held over each control step [N] (zero for steps < delay;
            the last sample's force acts on nothing).
        response: the plan's response (:class:`~jaxrl_delay.physics.criteria.BuildingResponse`).
        delay_steps, control_dt [s], solve_time_s [s], status: the problem and HiGHS's answer.
    """

    j1: float
    lower_bound_j1: float
    pre_arrival_j1: float
    forces: np.ndarray
    response: BuildingResponse
    delay_steps: int
    control_dt: float
    solve_time_s: float
    status: str

    @property
    def gap(self) -> float:
        """j1 - lower_bound_j1: the plan is optimal to within this."""
        return self.j1 - self.lower_bound_j1


class _Plan:
    """A :class:`~jaxrl_delay.physics.building_response.Controller` that replays a force plan."""

    def __init__(self, forces: np.ndarray):
        self.forces, self.k = forces, 0

    def reset(self) -> None:
        self.k = 0

    def command(self, y: np.ndarray) -> np.ndarray:
        self.k += 1
        return self.forces[self.k - 1]


def clairvoyant_bound(building: Building, motion: GroundMotion, control_dt: float = 0.01, delay_steps: int = 0,
                      tolerance: float = 1e-9, ipm_seconds: float = 90.0) -> BuildingClairvoyantBound:
    """The clairvoyant bound on J1: the device plan within each device's cap, zero over the first
    ``delay_steps`` control steps, that minimises the peak interstory drift ratio over every story
    and control sample of ``motion``.

    It is :func:`jaxrl_delay.baselines.bounds.clairvoyant_bound`'s linear programme in state-space
    form, with a vector of forces per step and one drift-ratio row per story: variables are the
    scaled forces, the forced part of the state after each step (in the real modal coordinates of
    :func:`jaxrl_delay.baselines.bounds._modal_coordinates` where they are well conditioned) and
    the peak z; constraints ``-z <= drift ratio <= z``. No actuator lag (the plan is the force).
    Its size grows with floors x devices x steps: the 3-story on El Centro (5370 steps) has about
    0.4 M non-zeros; the 20-story would have about 15 M, which is not attempted here. The plan
    is re-simulated and certified by the dual bound ``lambda . y_unc - sum_j caps . |g_j|`` with
    ``sum |lambda| = 1`` (``g`` by the adjoint recursion), as for one force.
    """
    if isinstance(delay_steps, bool) or int(delay_steps) != delay_steps or delay_steps < 0:
        raise ValueError(f"delay_steps: must be a whole number of control steps >= 0, got {delay_steps!r}")
    d = int(delay_steps)
    model = control_step_model(building, control_dt, substeps_for(motion.dt, control_dt))
    n, caps = building.n_floors, building.force_caps
    drift_ratio = building.interstory_drift_matrix() / building.story_heights[:, None]  # from u
    c = np.hstack([drift_ratio, np.zeros((n, n))])  # from x = [u, u']
    y_unc = simulate_building(building, motion, None, control_dt).displacement @ drift_ratio.T  # (T, stories)
    unc = float(np.abs(y_unc).max())
    pre = float(np.abs(y_unc[: d + 1]).max())  # samples 0..d: before the first force's effect
    n_samples = y_unc.shape[0]

    def result(forces, lower, seconds, status):
        response = simulate_building(building, motion, _Plan(forces), control_dt, 0, None, Sensors.full_state())
        j1 = float(story_drift_ratio_peaks(response, building.story_heights).max()) / unc
        return BuildingClairvoyantBound(j1, min(j1, lower / unc), pre / unc, forces, response, d, float(control_dt),
                                        seconds, status)

    n_forced = n_samples - 1 - d  # steps d .. T-2 carry a force that reaches a sample
    if n_forced < 1 or unc == 0 or pre == unc:
        why = ("the delay is not shorter than the record" if n_forced < 1 else "no uncontrolled response"
               if unc == 0 else "the uncontrolled peak occurs before the first force arrives")
        return result(np.zeros((n_samples, building.n_devices)), unc, 0.0, f"no LP needed: {why}")

    t0 = time.perf_counter()
    plan, lam, status = _solve_drift_lp(building, model, c, y_unc[d + 1:] / unc, unc, pre / unc, tolerance,
                                        ipm_seconds)
    seconds = time.perf_counter() - t0
    forces = np.zeros((n_samples, building.n_devices))
    forces[d:-1] = plan * caps
    lower = max(pre, _dual_bound(model.phi, model.gamma_f, c, y_unc[d + 1:], lam, caps))
    return result(forces, lower, seconds, status)


def _solve_drift_lp(building: Building, model, c, y, unc: float, floor: float, tolerance: float,
                    ipm_seconds: float):
    """Solve the clairvoyant LP for the uncontrolled drift ratios ``y`` (steps, stories) of the
    samples the plan reaches, over their peak ``unc`` (``floor``: the pre-arrival limit, in that
    unit); returns (plan (steps, devices) over the caps, the duals lambda
    (steps, stories) of the peak's rows, HiGHS's status line)."""
    n_forced, n_out = y.shape
    n2, caps = 2 * building.n_floors, building.force_caps
    modal = _modal_coordinates(model.phi, c.sum(axis=0))
    if modal is None:
        omega_1 = 2 * np.pi * float(building.natural_frequencies_hz[0])
        v = np.diag(np.r_[np.full(n2 // 2, 1.0), np.full(n2 // 2, omega_1)])
        phi_s = np.linalg.solve(v, model.phi @ v)
    else:
        v, phi_s = modal
    gamma_s = np.linalg.solve(v, model.gamma_f * caps) / unc  # per unit of force over its cap, in units of unc
    c_s = c @ v
    eye = sp.identity(n_forced, format="csr")
    below = sp.eye(n_forced, k=-1, format="csr")
    n_force_vars = n_forced * building.n_devices
    a_eq = sp.hstack([-sp.kron(eye, sp.csr_matrix(gamma_s)),
                      sp.kron(eye, sp.identity(n2)) - sp.kron(below, sp.csr_matrix(phi_s)),
                      sp.csr_matrix((n_forced * n2, 1))])
    out = sp.kron(eye, sp.csr_matrix(c_s))
    zeros = sp.csr_matrix((n_forced * n_out, n_force_vars))
    minus_one = sp.csr_matrix(-np.ones((n_forced * n_out, 1)))
    a_ub = sp.vstack([sp.hstack([zeros, out, minus_one]), sp.hstack([zeros, -out, minus_one])])
    cost = np.zeros(a_eq.shape[1])
    cost[-1] = 1.0
    bounds = np.empty((cost.size, 2))
    bounds[:n_force_vars] = (-1.0, 1.0)
    bounds[n_force_vars:-1] = (-np.inf, np.inf)
    bounds[-1] = (floor, np.inf)
    tight = {"primal_feasibility_tolerance": tolerance, "dual_feasibility_tolerance": tolerance}
    messages = []
    # Neither HiGHS method is always the faster: on the 3-story its interior point (with crossover)
    # solved Kobe (3000 steps) in 45 s against the dual simplex's 290 s, but had not solved El Centro
    # (5370 steps) after 12 min, which the simplex solved in 244 s. So the interior point gets
    # ``ipm_seconds`` first, then the simplex with tight tolerances solves it from scratch; HiGHS's
    # defaults, and the interior point without a limit, are the last resorts.
    tries = (("highs-ipm", {"time_limit": float(ipm_seconds)}), ("highs-ds", tight), ("highs-ds", {}), ("highs-ipm", {}))
    for method, options in tries:
        res = linprog(cost, A_ub=a_ub.tocsc(), b_ub=np.r_[-y.ravel(), y.ravel()], A_eq=a_eq.tocsc(),
                      b_eq=np.zeros(a_eq.shape[0]), bounds=bounds, method=method, options=options)
        if res.status == 0 and res.x is not None:
            break
        messages.append(f"{method}: {res.message}")
    else:
        raise RuntimeError("clairvoyant_bound: HiGHS did not solve the building's LP: " + "; ".join(messages))
    plan = np.clip(res.x[:n_force_vars].reshape(n_forced, -1), -1.0, 1.0)
    mu = np.asarray(res.ineqlin.marginals)
    lam = (-mu[: n_forced * n_out] + mu[n_forced * n_out:]).reshape(n_forced, n_out)
    return plan, lam, f"{method}: {res.message}"


def _dual_bound(phi, gamma_f, c, y_unc, lam, caps) -> float:
    """``lambda . y_unc - sum_j caps . |g_j|`` over ``sum |lambda|``: a lower bound on every plan's
    peak (``y_unc`` and ``lam`` (steps, stories) from the first sample a force reaches)."""
    total = float(np.abs(lam).sum())
    if not total > 0:
        return -np.inf
    lam = lam / total
    q = np.zeros(phi.shape[0])
    slack = 0.0
    for k in range(lam.shape[0] - 1, -1, -1):  # g_k = gamma_f^T q_k, q_k = c^T lam_k + phi^T q_(k+1)
        q = c.T @ lam[k] + phi.T @ q
        slack += float(np.abs(gamma_f.T @ q) @ caps)
    return float((lam * y_unc).sum() - slack)


# The names before the hindsight selection was called what it is (not a bound): kept for one
# release, each use warns with the new name.
_RENAMED = {"causal_bound": "hindsight_lqr", "BuildingCausalBound": "BuildingHindsightLQR"}

__getattr__ = module_getattr(__name__, globals(), _RENAMED, "a selection in hindsight, not a bound")
