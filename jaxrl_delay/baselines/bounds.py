"""The clairvoyant bound on what delayed control can do, and the tuned LQR, a strong causal baseline.

A delay only shifts the plan of a controller that knows the record, while a causal controller
facing an unknown record can do little once the delay is long. The clairvoyant bound is what a
controller that knows the record in advance can do: no causal controller can beat it. The tuned
LQR is a strong causal baseline (the LQR with the exact predictor, its force price tuned on the
training record), not a bound: a learner can be above it.

Clairvoyant bound (in-sample: the record is known in advance)
-------------------------------------------------------------
:func:`clairvoyant_bound` finds the force plan ``f_0 .. f_{T-1}`` [N] that stays within
``±force_max``, is zero for the first ``d`` control steps (nothing commanded has arrived yet) and
minimises the peak monitored displacement over the episode's control steps. The monitored
displacement at the end of control step ``t`` is linear in the plan::

    y_t(f) = y_t^unc + sum_{j <= t} h_{t-j} f_j,       h_k = c phi^k gamma_f,

with ``phi, gamma_f`` the env's exact map over one control step (force held, ground linear or held
between record samples: :func:`jaxrl_delay.physics.response.discretise`), so the problem is the
linear programme ``min z  s.t.  -z <= y_t(f) <= z,  |f_t| <= force_max,  f_t = 0 for t < d``.

Written with the impulse response, its constraint matrix is a dense lower-triangular Toeplitz
matrix: 36 M non-zeros at 6000 steps. The response does not decay enough to truncate it (a 1 %
damped 0.285 s oscillator loses a factor 1e-16 in about 170 s, three episodes). Measured with
HiGHS on two CPU cores (``paper_matched``, Lucerne 260, zero delay): 3.7 s at 1000 steps, 12 s and
1 GB at 2000 steps, and at 6000 steps no solution within 400 s at 6 GB. Constraint generation on
dense rows (solve on the steps near the peaks, add the violated ones, repeat) does not converge
fast either: the reduced problems leave the plan free elsewhere, so each round's plan overshoots
at new steps (three-story: 2900 rows and 500 s after 15 rounds, not finished).

This module poses the same LP in state-space form instead: the forced part of the state ``xi_k``
is a variable and the dynamics are equality constraints ``xi_{k+1} = phi xi_k + gamma_f f_k``;
``y^unc`` (float64) is the right-hand side. The state is in real modal coordinates (2x2 blocks of
``phi``, each scaled so its share of the monitored displacement has unit weight), so each dynamics
row has at most 4 non-zeros: 0.2 M non-zeros in all for an SDOF at 6000 steps. Forces are scaled
by ``force_max`` and displacements by the uncontrolled peak. HiGHS's dual simplex, with
feasibility tolerances of 1e-10, solves the 6000-step SDOF problem in under a second and the
three-story one in 2-12 s (modal coordinates make it 5-8 times faster than physical ones).

The number reported is not HiGHS's objective: the returned plan (clipped to the cap, zero before
the delay) is re-simulated in float64 and its true peak is reported, together with a certified
lower bound on the optimum from the LP duals. For any weights ``lambda_t`` with ``sum |lambda_t| =
1`` every feasible plan has::

    peak(f) >= sum_t lambda_t y_t(f) >= lambda . y^unc - force_max || H^T lambda ||_1

(``H^T lambda`` is one backward, adjoint recursion), and no plan beats the uncontrolled peak
before the first force arrives. ``gap = peak - lower bound`` is therefore a proof of optimality to
within ``gap`` metres, independent of HiGHS's tolerances; it is ~1e-16 m in practice.

The same LP bounds any plant: :func:`clairvoyant_drift_bound` has a force vector per step (one per
device, each within its cap) and one row per story, and minimises the peak interstory drift ratio
(J1's numerator); its plan is re-simulated with :func:`~jaxrl_delay.physics.response.simulate_building`
and certified by the same duals. Its size grows with states x devices x steps, so it is practical on
the smaller buildings only.

Baselines (not bounds: a learner can be above them)
--------------------------------------------------
:func:`tuned_lqr` is the single-device LQR with the exact predictor, its force price tuned on the
training record (in-sample; :func:`score_lqr` scores a tuned weight on a held-out record).
:func:`hindsight_lqr` picks, per record, the best of the full-state multi-device LQR designs of
:data:`CANDIDATES`, knowing the outcome: an optimistic reference for linear control with the exact
model, not a controller. Both include "do nothing", so neither is below 0 % on its own record. The
weights are tuned for a linear law only: a nonlinear or learned controller can do better on the
same record. Units are SI throughout.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from ..envs.structural import EnvConfig, make_env, make_params
from ..physics.criteria import Response, story_drift_ratio_peaks
from ..physics.ground_motion import GroundMotion
from ..physics.plant import Plant, check_number
from ..physics.response import check_delay_steps, discretise, ground_windows, recurse, simulate_building, substeps_for
from ..physics.sensors import Sensors
from ..renamed import module_getattr
from .lqg import DEFAULT_R_WEIGHT, LQGDesign, _check_force, lqr_policy_rollout, make_full_state_lqr, make_lqr

__all__ = [
    "DEFAULT_R_GRID",
    "ClairvoyantBound",
    "LQRScore",
    "TunedLQR",
    "clairvoyant_bound",
    "score_lqr",
    "tuned_lqr",
    "Candidate",
    "CANDIDATES",
    "BuildingHindsightLQR",
    "BuildingClairvoyantBound",
    "hindsight_lqr",
    "clairvoyant_drift_bound",
]

# The default control weights of the tuned LQR: 1e-4 .. 1e8 times the LQR default r = 1, in half
# decades. :func:`tuned_lqr` walks it upwards and stops at the first weight whose applied force is
# (almost) zero, extending it by decades when it ends before that.
DEFAULT_R_GRID = tuple(float(r) for r in DEFAULT_R_WEIGHT * np.logspace(-4, 8, 25))


def _delay_steps(delay_s: float, control_dt: float) -> int:
    delay_s = float(delay_s)
    if not math.isfinite(delay_s) or delay_s < 0:
        raise ValueError(f"delay: must be non-negative, got {delay_s!r} s")
    steps = delay_s / control_dt
    if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
        raise ValueError(f"delay: {delay_s!r} s is not a whole number of control steps of {control_dt} s")
    return round(steps)


def _read_only(a) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


def _pct(peak: float, reference: float) -> float:
    return 100.0 * (1.0 - peak / reference) if reference > 0 else 0.0


@dataclasses.dataclass(frozen=True)
class _Episode:
    """The env's exact control-step model of one episode, in float64."""

    phi: np.ndarray  # (2n, 2n)
    gamma_f: np.ndarray  # (2n,) per N
    drive: np.ndarray  # (T, 2n) the ground's part of each step's state increment
    c: np.ndarray  # (2n,) monitored displacement from the state
    y_unc: np.ndarray  # (T,) uncontrolled monitored displacement at the end of each step [m]

    def displacement(self, forces: np.ndarray) -> np.ndarray:
        """Monitored displacement [m] at the end of each control step under ``forces`` [N]."""
        x = recurse(self.phi, self.drive + np.outer(forces, self.gamma_f))
        return x[1:] @ self.c


def _episode(structure: Plant, motion: GroundMotion, control_dt: float, episode_steps: int,
             interpolation: str) -> _Episode:
    model = discretise(structure, control_dt, substeps_for(motion.dt, control_dt), interpolation)
    phi, gamma_f, gamma_g = model.phi, model.gamma_f[:, 0], model.gamma_g
    windows = ground_windows(motion, control_dt, model.substeps, episode_steps)
    drive = windows @ gamma_g.T
    c = structure.output_matrices()["displacement"][0][structure.monitored]
    y_unc = recurse(phi, drive)[1:] @ c
    return _Episode(phi, gamma_f, drive, c, y_unc)


# --------------------------------------------------------------------------------------
# The clairvoyant bound
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ClairvoyantBound:
    """The best open-loop plan for a known record, and its certificate.

    Attributes:
        improvement_pct: 100 (1 - peak_displacement / uncontrolled_peak).
        peak_displacement: the true peak |monitored displacement| [m] of ``forces`` at the
            episode's control steps (re-simulated in float64, not the LP's objective).
        uncontrolled_peak: the same without force [m].
        forces: (T,) the plan [N], the force applied over each control step (zero for steps < delay;
            the command issued at step t is ``forces[t + delay]``).
        displacement: (T,) the monitored displacement [m] at the end of each step under the plan.
        pre_arrival_peak: the uncontrolled peak over steps 0 .. delay-1, before the first force can
            change the response [m]: no plan can beat it (0 at zero delay).
        pre_arrival_limit_pct: the improvement that limit allows.
        lower_bound: a certified lower bound on the optimal peak [m] (LP duals; see the module).
        gap: peak_displacement - lower_bound [m]: the plan is optimal to within this.
        iterations: HiGHS's iterations (0 when no LP was needed).
        solve_time_s: wall time of the LP solve [s].
        delay_steps, force_max [N], control_dt [s]: the problem.
        status: HiGHS's message, or why no LP was solved.
    """

    improvement_pct: float
    peak_displacement: float
    uncontrolled_peak: float
    forces: np.ndarray
    displacement: np.ndarray
    pre_arrival_peak: float
    pre_arrival_limit_pct: float
    lower_bound: float
    gap: float
    iterations: int
    solve_time_s: float
    delay_steps: int
    force_max: float
    control_dt: float
    status: str

    def __post_init__(self):
        object.__setattr__(self, "forces", _read_only(self.forces))
        object.__setattr__(self, "displacement", _read_only(self.displacement))

    @property
    def gap_pct(self) -> float:
        """The gap in percentage points of improvement."""
        return 100.0 * self.gap / self.uncontrolled_peak if self.uncontrolled_peak > 0 else 0.0

    @property
    def reaches_pre_arrival_limit(self) -> bool:
        """Whether the plan's peak is the pre-arrival peak (to 1e-9 of the uncontrolled peak)."""
        return self.peak_displacement <= self.pre_arrival_peak + 1e-9 * self.uncontrolled_peak


def _modal_coordinates(phi: np.ndarray, c: np.ndarray):
    """Real block-diagonal coordinates ``x = V q`` of ``phi`` (2x2 blocks for complex pairs).

    Each block is scaled so that its part of the output row ``c V`` has unit norm. Returns
    (V, block-diagonal V^-1 phi V) or None when ``phi``'s eigenvectors are ill-conditioned.
    """
    n2 = phi.shape[0]
    lam, vec = np.linalg.eig(phi)
    tol = 1e-12 * max(1.0, float(np.abs(lam).max()))
    columns, blocks = [], []
    for i in np.argsort(-np.abs(lam), kind="stable"):
        if lam[i].imag > tol:
            columns += [vec[:, i].real, vec[:, i].imag]
            blocks.append(2)
        elif abs(lam[i].imag) <= tol:
            columns.append(vec[:, i].real)
            blocks.append(1)
    if len(columns) != n2:
        return None
    v = np.array(columns).T
    if np.linalg.cond(v) > 1e8:
        return None
    cv = c @ v
    k = 0
    for size in blocks:
        norm = float(np.linalg.norm(cv[k : k + size]))
        if not norm > 1e-12 * float(np.abs(cv).max()):
            norm = float(np.linalg.norm(v[:, k : k + size]))
        v[:, k : k + size] /= norm
        k += size
    full = np.linalg.solve(v, phi @ v)
    block_diag = np.zeros_like(full)
    k = 0
    for size in blocks:
        block_diag[k : k + size, k : k + size] = full[k : k + size, k : k + size]
        k += size
    return v, block_diag


def _lp_coordinates(phi: np.ndarray, c: np.ndarray, velocity_scale: float):
    """(V, V^-1 phi V) with the state ``x = V q`` the LP uses.

    The modal coordinates of :func:`_modal_coordinates` for the summed output rows ``c`` (n_out, n_x)
    where they are well conditioned (each dynamics row then has at most 4 non-zeros, and HiGHS runs
    several times faster on an MDOF plant), else the physical ones with velocities scaled by
    ``velocity_scale`` [1/s] against displacements.
    """
    modal = _modal_coordinates(phi, c.sum(axis=0))
    if modal is not None:
        return modal
    n = phi.shape[0] // 2
    v = np.diag(np.r_[np.full(n, 1.0), np.full(n, velocity_scale)])
    return v, np.linalg.solve(v, phi @ v)


def _highs_tries(tolerance: float, ipm_seconds: float | None = None) -> list:
    """HiGHS's methods in the order tried: the dual simplex with feasibility ``tolerance``, then
    HiGHS's defaults (1e-7), then its interior point.

    ``ipm_seconds`` puts the interior point (with crossover), limited to that many seconds, first:
    neither method is always the faster on a building. On the 3-story the interior point solved
    Kobe (3000 steps) in 45 s against the dual simplex's 290 s, but had not solved El Centro
    (5370 steps) after 12 min, which the simplex solved in 244 s.
    """
    tight = {"primal_feasibility_tolerance": tolerance, "dual_feasibility_tolerance": tolerance}
    tries = [("highs-ds", tight), ("highs-ds", {}), ("highs-ipm", {})]
    if ipm_seconds is not None:
        tries.insert(0, ("highs-ipm", {"time_limit": float(ipm_seconds)}))
    return tries


def _solve_lp(phi_s: np.ndarray, gamma_s: np.ndarray, c_s: np.ndarray, y: np.ndarray, floor: float,
              tries: list):
    """Solve the state-space LP of the module docstring in scaled coordinates.

    ``phi_s`` (n_x, n_x) and ``gamma_s`` (n_x, n_devices) are one control step of the forced state
    per unit of force over its cap, ``c_s`` (n_out, n_x) the scaled outputs, ``y`` (steps, n_out)
    their uncontrolled values at the steps the plan reaches, ``floor`` the pre-arrival limit in
    that unit. Variables: the scaled forces, the forced state after each step, the peak z.
    Returns (plan (steps, n_devices) in [-1, 1], the duals lambda (steps, n_out) of the peak's
    rows, HiGHS's result, the method and options that solved it).
    """
    n_forced, n_out = y.shape
    n_x, n_devices = gamma_s.shape
    eye = sp.identity(n_forced, format="csr")
    below = sp.eye(n_forced, k=-1, format="csr")
    n_force_vars = n_forced * n_devices
    a_eq = sp.hstack([-sp.kron(eye, sp.csr_matrix(gamma_s)),
                      sp.kron(eye, sp.identity(n_x)) - sp.kron(below, sp.csr_matrix(phi_s)),
                      sp.csr_matrix((n_forced * n_x, 1))])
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
    messages = []
    for method, options in tries:
        res = linprog(cost, A_ub=a_ub.tocsc(), b_ub=np.r_[-y.ravel(), y.ravel()], A_eq=a_eq.tocsc(),
                      b_eq=np.zeros(a_eq.shape[0]), bounds=bounds, method=method, options=options)
        if res.status == 0 and res.x is not None:
            break
        messages.append(f"{method} {options}: {res.message}")
    else:
        raise RuntimeError("clairvoyant bound: HiGHS did not solve the LP: " + "; ".join(messages))
    plan = np.clip(res.x[:n_force_vars].reshape(n_forced, n_devices), -1.0, 1.0)
    # Multipliers of y_t <= z and -y_t <= z (scipy's marginals are <= 0 for <= rows).
    mu = np.asarray(res.ineqlin.marginals)
    lam = (-mu[: n_forced * n_out] + mu[n_forced * n_out :]).reshape(n_forced, n_out)
    return plan, lam, res, method, options


def _dual_bound(phi, gamma_f, c, y_unc, lam, caps, one_output: bool = False) -> float:
    """``lambda . y_unc - sum_k caps . |g_k|`` over ``sum |lambda|``: a lower bound on every plan's peak.

    ``y_unc`` and ``lam`` (steps, n_out) from the first step a force reaches; ``c`` (n_out, n_x),
    ``gamma_f`` (n_x, n_devices), ``caps`` (n_devices,) [N]. ``g_k = gamma_f^T q_k`` by the adjoint
    recursion ``q_k = c^T lambda_k + phi^T q_(k+1)``. ``one_output`` (one output, one device) sums
    in the order the monitored-displacement bound has always used: a dot product and one cap
    times the summed ``|g|``, where the general form sums ``caps . |g_k|`` step by step.
    """
    total = float(np.abs(lam).sum())
    if not total > 0:
        return -np.inf
    lam = lam / total
    q = np.zeros(phi.shape[0])
    g = np.empty((lam.shape[0], gamma_f.shape[1]))
    for k in range(lam.shape[0] - 1, -1, -1):
        q = c.T @ lam[k] + phi.T @ q
        g[k] = gamma_f.T @ q
    if one_output:
        return float(lam[:, 0] @ y_unc[:, 0] - caps[0] * np.abs(g[:, 0]).sum())
    slack = 0.0
    for k in range(lam.shape[0] - 1, -1, -1):  # in the recursion's order (Python's sum() rounds otherwise)
        slack += float(np.abs(g[k]) @ caps)
    return float((lam * y_unc).sum() - slack)


def clairvoyant_bound(
    structure: Plant,
    motion: GroundMotion,
    *,
    delay_s: float,
    force_max: float = 10e3,
    control_dt: float = 0.01,
    episode_steps: int = 6000,
    interpolation: str = "linear",
    tolerance: float = 1e-10,
) -> ClairvoyantBound:
    """The clairvoyant bound: the best plan within ±``force_max`` [N] that starts after the delay.

    ``delay_s`` [s] must be a whole number of control steps of ``control_dt`` [s]; a delay of the
    whole episode or more gives the all-zero plan (0 %). ``interpolation`` is the env's
    ``ground_interpolation``. ``tolerance`` is HiGHS's primal and dual feasibility tolerance (its
    default 1e-7 is the fallback if HiGHS fails with it); the reported ``gap`` does not rely on it.
    See the module docstring for the LP and its certificate.
    """
    force_max = check_number("force_max [N]", force_max, allow_zero=True)
    if int(episode_steps) != episode_steps or episode_steps < 1:
        raise ValueError(f"episode_steps: must be a positive whole number, got {episode_steps!r}")
    episode_steps = int(episode_steps)
    d = _delay_steps(delay_s, control_dt)
    ep = _episode(structure, motion, control_dt, episode_steps, interpolation)
    unc = float(np.abs(ep.y_unc).max())
    pre = float(np.abs(ep.y_unc[:d]).max()) if d > 0 else 0.0
    common = {"uncontrolled_peak": unc, "pre_arrival_peak": pre, "pre_arrival_limit_pct": _pct(pre, unc),
              "delay_steps": d, "force_max": force_max, "control_dt": float(control_dt)}
    if d >= episode_steps or force_max == 0 or unc == 0 or pre == unc:
        why = ("the delay is not shorter than the episode" if d >= episode_steps
               else "no force allowed" if force_max == 0
               else "no uncontrolled response" if unc == 0
               else "the uncontrolled peak occurs before the first force arrives")
        return ClairvoyantBound(
            improvement_pct=0.0, peak_displacement=unc, forces=np.zeros(episode_steps),
            displacement=ep.y_unc, lower_bound=unc, gap=0.0, iterations=0, solve_time_s=0.0,
            status=f"no LP needed: {why}; the all-zero plan is optimal", **common,
        )
    omega_1 = float(structure.natural_frequencies[0])
    tolerance = float(tolerance)
    t0 = time.perf_counter()
    # The forced state is unc * V q and the force force_max * s, so every LP number is O(1).
    c, gamma_f = ep.c[None, :], ep.gamma_f[:, None]
    v, phi_s = _lp_coordinates(ep.phi, c, omega_1 * unc / unc)
    gamma_s = np.linalg.solve(v, ep.gamma_f) * force_max / unc
    plan, lam, res, method, options = _solve_lp(phi_s, gamma_s[:, None], (ep.c @ v)[None, :],
                                                ep.y_unc[d:, None] / unc, pre / unc, _highs_tries(tolerance))
    solve_s = time.perf_counter() - t0
    forces = np.zeros(episode_steps)
    forces[d:] = plan[:, 0] * force_max
    y = ep.displacement(forces)
    peak = float(np.abs(y).max())
    if peak > unc:  # cannot happen at the optimum; guards against a failed solve all the same
        forces, y, peak = np.zeros(episode_steps), ep.y_unc, unc
    lower = max(pre, _dual_bound(ep.phi, gamma_f, c, ep.y_unc[d:, None], lam, np.array([force_max]), True))
    solver = method + (f" (feasibility tolerance {tolerance:g})" if options else " (defaults)")
    return ClairvoyantBound(
        improvement_pct=_pct(peak, unc), peak_displacement=peak, forces=forces, displacement=y,
        lower_bound=lower, gap=peak - lower, iterations=int(res.nit), solve_time_s=solve_s,
        status=f"{solver}: {res.message}", **common,
    )


# --------------------------------------------------------------------------------------
# The tuned LQR (a causal baseline, not a bound)
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class LQRScore:
    """One LQR weight on one record. ``r_weight`` None is "do nothing" (no force).

    peak_displacement, uncontrolled_peak [m] (monitored floor, at control steps; the forces the
    env's rollout applied, re-simulated in float64 with the env's exact model); peak_force [N]
    (applied); improvement_pct = 100 (1 - peak / uncontrolled peak); gain (2n,) or None;
    force: the command mode, ``"levels"`` (rounded to the env's force levels) or
    ``"continuous"`` (the LQR force clipped to ±force_max).
    """

    r_weight: float | None
    improvement_pct: float
    peak_displacement: float
    uncontrolled_peak: float
    peak_force: float
    gain: np.ndarray | None = None
    force: str = "levels"

    def __post_init__(self):
        _check_force(self.force, "LQRScore")
        if self.gain is not None:
            object.__setattr__(self, "gain", _read_only(self.gain))


@dataclasses.dataclass(frozen=True)
class TunedLQR(LQRScore):
    """The tuned LQR: the best :class:`LQRScore` on the tuning record (``r_weight`` and ``gain`` None when
    doing nothing wins), a causal baseline, with ``table``, every candidate tried (do nothing first, then
    the weights in increasing order), and ``delay_steps``, the delay in control steps."""

    table: tuple[LQRScore, ...] = ()
    delay_steps: int = 0


def _env_config(env_config: EnvConfig | None, env_kw: dict, delay: int) -> EnvConfig:
    config = dataclasses.replace(env_config or EnvConfig(), **env_kw)
    if delay > config.d_max_steps and delay < config.episode_steps:
        config = dataclasses.replace(config, d_max_steps=delay)
    return config


class _Scorer:
    """Scores LQR weights on one record at one delay (the env built once)."""

    def __init__(self, structure, motion, delay_s, env_config, env_kw, q_weights, force="levels"):
        self.force = _check_force(force, "tuned LQR")
        self.structure = structure
        self.q_weights = tuple(q_weights)
        probe = dataclasses.replace(env_config or EnvConfig(), **env_kw)
        self.delay = _delay_steps(delay_s, probe.control_dt)
        self.config = _env_config(env_config, env_kw, self.delay)
        ep = _episode(structure, motion, self.config.control_dt, self.config.episode_steps,
                      self.config.ground_interpolation)
        self.episode = ep
        self.unc = float(np.abs(ep.y_unc).max())
        self.feasible = self.delay < self.config.episode_steps
        if self.feasible:
            self.env = make_env(structure, self.config)
            self.params = make_params(structure, motion, self.config, delay_s=delay_s)

    def nothing(self) -> LQRScore:
        return LQRScore(None, 0.0, self.unc, self.unc, 0.0, force=self.force)

    def __call__(self, r_weight: float | None) -> LQRScore:
        if r_weight is None or not self.feasible:
            return self.nothing()
        controller = make_lqr(self.structure, self.config, force=self.force, q_weights=self.q_weights,
                              r_weight=float(r_weight))
        hist = lqr_policy_rollout(self.env, self.params, controller, predictor=True)
        # The env runs in float32; the forces it applied are scored in float64, so that a run whose
        # forces are all zero scores the uncontrolled peak exactly (and ties with doing nothing).
        forces = np.asarray(hist["force_applied"], np.float64)
        peak = float(np.abs(self.episode.displacement(forces)).max())
        peak_force = float(np.abs(forces).max())
        return LQRScore(float(r_weight), _pct(peak, self.unc), peak, self.unc, peak_force, controller.gain,
                        force=self.force)


def score_lqr(
    structure: Plant,
    motion: GroundMotion,
    *,
    delay_s: float,
    r_weight: float | None,
    env_config: EnvConfig | None = None,
    q_weights: Sequence[float] = (1.0, 1.0),
    force: str = "levels",
    **env_kw,
) -> LQRScore:
    """Score the predictor LQR with weight ``r_weight`` (None: do nothing) on ``motion``.

    For a held-out score pass the weight tuned on another record (``tuned_lqr(...).r_weight``).
    ``force`` and ``env_kw`` as for :func:`tuned_lqr`.
    """
    return _Scorer(structure, motion, delay_s, env_config, env_kw, q_weights, force)(r_weight)


def tuned_lqr(
    structure: Plant,
    motion: GroundMotion,
    *,
    delay_s: float,
    env_config: EnvConfig | None = None,
    r_grid: Sequence[float] | None = None,
    q_weights: Sequence[float] = (1.0, 1.0),
    extend: bool = True,
    force: str = "levels",
    **env_kw,
) -> TunedLQR:
    """The tuned LQR: the predictor LQR with its weight tuned on ``motion``, or doing nothing.

    ``r_grid`` (default :data:`DEFAULT_R_GRID`) lists the weights to try; they are tried in
    increasing order up to the first whose applied force is "almost none" (at most 1e-3 of the
    largest force level; larger weights only weaken the gain further). If the grid ends before
    that and ``extend`` is set, it grows by decades (at most 12 more). The weight with the smallest
    peak displacement wins; doing nothing wins ties. Peaks are of the applied forces re-simulated in
    float64 (:class:`LQRScore`). ``env_kw`` overrides fields of ``env_config`` (default
    :class:`EnvConfig`), e.g. ``episode_steps``; ``d_max_steps`` is raised to the delay when needed.
    ``force``: ``"levels"`` (the LQR force rounded to the env's force levels, the default) or
    ``"continuous"`` (the LQR force clipped to ±force_max, applied as it is); the result records it.
    """
    scorer = _Scorer(structure, motion, delay_s, env_config, env_kw, q_weights, force)
    grid = sorted(float(r) for r in (DEFAULT_R_GRID if r_grid is None else r_grid))
    if any(not (math.isfinite(r) and r > 0) for r in grid):
        raise ValueError(f"r_grid: weights must be positive and finite, got {grid!r}")
    table = [scorer.nothing()]
    if scorer.feasible:
        almost_none = 1e-3 * float(np.abs(scorer.config.levels).max())
        for r in grid:
            table.append(scorer(r))
            if table[-1].peak_force <= almost_none:
                break
        else:
            r = grid[-1] if grid else DEFAULT_R_WEIGHT
            for _ in range(12 if extend else 0):
                if table[-1].r_weight is not None and table[-1].peak_force <= almost_none:
                    break
                r *= 10.0
                table.append(scorer(r))
    best = min(table, key=lambda s: s.peak_displacement)  # min keeps the first: do nothing wins ties
    chosen = {field.name: getattr(best, field.name) for field in dataclasses.fields(LQRScore)}
    return TunedLQR(**chosen, table=tuple(table), delay_steps=scorer.delay)


@dataclasses.dataclass(frozen=True)
class Candidate:
    """One tuned design: ``r_factor`` times the design rule's force price r [-]; ``drift_only``
    weighs the story drift ratios alone (acceleration weight 0) instead of the rule's mix."""

    r_factor: float
    drift_only: bool = False

    def __post_init__(self):
        check_number("Candidate.r_factor (a multiple of r)", self.r_factor)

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

    response: Response | None
    scores: dict
    candidate: Candidate | None
    tried: tuple[float, ...]
    candidates: tuple[Candidate, ...] = ()


SMALLEST_R_FACTOR = 1e-6  # the extension below the grid stops here


def hindsight_lqr(
    building: Plant,
    motion: GroundMotion,
    rule: LQGDesign,
    score: Callable[[Response], dict],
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
            controller = make_full_state_lqr(building, control_dt, delay_steps, candidate.design(rule))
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
            float64 with :func:`~jaxrl_delay.physics.response.simulate_building` (not the
            LP's objective).
        lower_bound_j1: a certified lower bound on the optimal J1 (the LP's duals, or the
            pre-arrival limit), independent of HiGHS's tolerances.
        pre_arrival_j1: the uncontrolled peak before the first force arrives, over the whole peak:
            no plan does better.
        forces: (T, n_devices) the force held over each control step [N] (zero for steps < delay;
            the last sample's force acts on nothing).
        response: the plan's response (:class:`~jaxrl_delay.physics.criteria.Response`).
        delay_steps, control_dt [s], solve_time_s [s], status: the problem and HiGHS's answer.
    """

    j1: float
    lower_bound_j1: float
    pre_arrival_j1: float
    forces: np.ndarray
    response: Response
    delay_steps: int
    control_dt: float
    solve_time_s: float
    status: str

    @property
    def gap(self) -> float:
        """j1 - lower_bound_j1: the plan is optimal to within this."""
        return self.j1 - self.lower_bound_j1


class _Plan:
    """A :class:`~jaxrl_delay.physics.response.Controller` that replays a force plan."""

    def __init__(self, forces: np.ndarray):
        self.forces, self.k = forces, 0

    def reset(self) -> None:
        self.k = 0

    def command(self, y: np.ndarray) -> np.ndarray:
        self.k += 1
        return self.forces[self.k - 1]


def clairvoyant_drift_bound(building: Plant, motion: GroundMotion, control_dt: float = 0.01, delay_steps: int = 0,
                            tolerance: float = 1e-9, ipm_seconds: float = 90.0) -> BuildingClairvoyantBound:
    """The clairvoyant bound on J1: the device plan within each device's cap, zero over the first
    ``delay_steps`` control steps, that minimises the peak interstory drift ratio over every story
    and control sample of ``motion`` (the module docstring's LP, one row per story, no actuator lag).

    Its size grows with floors x devices x steps: the 3-story on El Centro (5370 steps) has about
    0.4 M non-zeros; the 20-story would have about 15 M, which is not attempted here.
    ``tolerance``: HiGHS's feasibility tolerance; ``ipm_seconds``: the interior point's first try
    [s] (:func:`_highs_tries`).
    """
    d = check_delay_steps(delay_steps)
    model = discretise(building, control_dt, substeps_for(motion.dt, control_dt))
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
    omega_1 = 2 * np.pi * float(building.natural_frequencies_hz[0])
    v, phi_s = _lp_coordinates(model.phi, c, omega_1)
    gamma_s = np.linalg.solve(v, model.gamma_f * caps) / unc  # per unit of force over its cap, in units of unc
    plan, lam, res, method, _ = _solve_lp(phi_s, gamma_s, c @ v, y_unc[d + 1:] / unc, pre / unc,
                                          _highs_tries(tolerance, ipm_seconds))
    seconds = time.perf_counter() - t0
    forces = np.zeros((n_samples, building.n_devices))
    forces[d:-1] = plan * caps
    lower = max(pre, _dual_bound(model.phi, model.gamma_f, c, y_unc[d + 1:], lam, caps))
    return result(forces, lower, seconds, f"{method}: {res.message}")


# Old names, kept for one release: each use warns with the new name.
_RENAMED = {"causal_bound": "tuned_lqr", "CausalBound": "TunedLQR", "BuildingCausalBound": "BuildingHindsightLQR"}

__getattr__ = module_getattr(__name__, globals(), _RENAMED, "a baseline or a selection in hindsight, not a bound")
