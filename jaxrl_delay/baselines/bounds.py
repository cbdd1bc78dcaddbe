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
between record samples: :func:`jaxrl_delay.envs.structural.control_model`), so the problem is the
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

Tuned LQR (LQR with the exact model and the exact predictor: a baseline, not a bound)
-------------------------------------------------------------------------------------
:func:`tuned_lqr` runs :func:`jaxrl_delay.baselines.lqr.lqr_policy_rollout` with
``predictor=True`` (the state predicted through the delay line with the exact model, zero ground
motion ahead) for each control weight ``r`` of a log grid, from forces saturating at every step up
to a weight where the force is (almost) zero, and keeps the weight with the smallest peak
displacement. "Do nothing" is a candidate too, so the tuned LQR is never below 0 % on its tuning
record. The tuning is in-sample; :func:`score_lqr` scores a tuned weight on another (held-out)
record. By default (``force="levels"``) the controller sees the env's action set (the LQR force
is rounded to the nearest force level), exactly as the LQR rows of the results table. With
``force="continuous"`` it commands the LQR force clipped to ``±force_max`` as it is (no
levels; :data:`jaxrl_delay.baselines.lqr.FORCE_MODES`): the same controller without the
quantisation. Every :class:`LQRScore` and :class:`TunedLQR` records which (``force``).
The weight is tuned for this linear law only: a nonlinear or learned controller can do better on
the same record, so a learner above the tuned LQR is no contradiction.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from ..envs.structural import (
    EnvConfig,
    control_model,
    ground_windows,
    make_env,
    make_params,
)
from ..physics.ground_motion import GroundMotion
from ..physics.simulation import recurse
from ..physics.structure import Structure
from ..renamed import module_getattr
from .lqr import DEFAULT_R_WEIGHT, _check_force, lqr_policy_rollout, make_lqr

__all__ = [
    "DEFAULT_R_GRID",
    "ClairvoyantBound",
    "LQRScore",
    "TunedLQR",
    "clairvoyant_bound",
    "score_lqr",
    "tuned_lqr",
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


def _episode(structure: Structure, motion: GroundMotion, control_dt: float, episode_steps: int,
             interpolation: str) -> _Episode:
    substeps, phi, gamma_f, gamma_g = control_model(structure, motion.dt, control_dt, interpolation)
    windows = ground_windows(motion, control_dt, substeps, episode_steps)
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


def _plan_lp(ep: _Episode, d: int, force_max: float, y_scale: float, v_scale: float, floor: float,
             tolerance: float):
    """Solve the state-space LP; return (plan [N] of the steps d..T-1, lambda (T-d,), result).

    Coordinates: the modal ones of :func:`_modal_coordinates` where they are well conditioned (each
    dynamics row then has at most 4 non-zeros, and HiGHS runs several times faster on an MDOF
    structure), else the physical ones with displacements scaled by ``y_scale`` and velocities by
    ``v_scale``. The forced state is ``y_scale * V xi``, the force ``force_max * s``.
    """
    n2 = ep.phi.shape[0]
    nf = ep.y_unc.shape[0] - d
    modal = _modal_coordinates(ep.phi, ep.c)
    if modal is None:
        v = np.diag(np.r_[np.full(n2 // 2, 1.0), np.full(n2 // 2, v_scale / y_scale)])
        phi_s = np.linalg.solve(v, ep.phi @ v)
    else:
        v, phi_s = modal
    gamma_s = np.linalg.solve(v, ep.gamma_f) * force_max / y_scale
    c_s = ep.c @ v
    # Variables: s (nf forces / force_max), xi (nf states after each forced step), z.
    eye = sp.identity(nf, format="csr")
    below = sp.eye(nf, k=-1, format="csr")
    a_eq = sp.hstack([
        -sp.kron(eye, sp.csr_matrix(gamma_s[:, None])),
        sp.kron(eye, sp.identity(n2)) - sp.kron(below, sp.csr_matrix(phi_s)),
        sp.csr_matrix((nf * n2, 1)),
    ])
    out = sp.kron(eye, sp.csr_matrix(c_s[None, :]))
    zeros = sp.csr_matrix((nf, nf))
    minus_one = sp.csr_matrix(-np.ones((nf, 1)))
    a_ub = sp.vstack([sp.hstack([zeros, out, minus_one]), sp.hstack([zeros, -out, minus_one])])
    y = ep.y_unc[d:] / y_scale
    cost = np.zeros(nf * (n2 + 1) + 1)
    cost[-1] = 1.0
    bounds = np.empty((cost.size, 2))
    bounds[:nf] = (-1.0, 1.0)
    bounds[nf:-1] = (-np.inf, np.inf)
    bounds[-1] = (floor / y_scale, np.inf)
    problem = {"c": cost, "A_ub": a_ub.tocsc(), "b_ub": np.r_[-y, y], "A_eq": a_eq.tocsc(),
               "b_eq": np.zeros(nf * n2), "bounds": bounds}
    tight = {"primal_feasibility_tolerance": tolerance, "dual_feasibility_tolerance": tolerance}
    tries = [("highs-ds", tight), ("highs-ds", {}), ("highs-ipm", {})]
    messages = []
    for method, options in tries:  # HiGHS's defaults (1e-7) are the fallback if tight ones fail
        res = linprog(**problem, method=method, options=options)
        if res.status == 0 and res.x is not None:
            res["solver"] = f"{method}" + (f" (feasibility tolerance {tolerance:g})" if options else " (defaults)")
            break
        messages.append(f"{method} {options}: {res.message}")
    else:
        raise RuntimeError("clairvoyant_bound: HiGHS did not solve the LP: " + "; ".join(messages))
    plan = np.clip(res.x[:nf], -1.0, 1.0) * force_max
    # Multipliers of y_t <= z and -y_t <= z (scipy's marginals are <= 0 for <= rows).
    mu = np.asarray(res.ineqlin.marginals)
    return plan, -mu[:nf] + mu[nf:], res


def _dual_bound(ep: _Episode, d: int, lam: np.ndarray, force_max: float) -> float:
    """lambda . y_unc - force_max ||H^T lambda||_1 over ||lambda||_1 (steps d..T-1): a lower bound."""
    total = float(np.abs(lam).sum())
    if not total > 0:
        return -np.inf
    lam = lam / total
    # g_j = sum_{t >= j} lambda_t c phi^(t-j) gamma_f, by the adjoint recursion q_j = c lambda_j + phi^T q_{j+1}.
    q = np.zeros_like(ep.c)
    g = np.empty(lam.size)
    for k in range(lam.size - 1, -1, -1):
        q = ep.c * lam[k] + ep.phi.T @ q
        g[k] = ep.gamma_f @ q
    return float(lam @ ep.y_unc[d:] - force_max * np.abs(g).sum())


def clairvoyant_bound(
    structure: Structure,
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
    force_max = float(force_max)
    if not (math.isfinite(force_max) and force_max >= 0):
        raise ValueError(f"force_max: must be non-negative [N], got {force_max!r}")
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
    t0 = time.perf_counter()
    plan, lam, res = _plan_lp(ep, d, force_max, unc, omega_1 * unc, pre, float(tolerance))
    solve_s = time.perf_counter() - t0
    forces = np.zeros(episode_steps)
    forces[d:] = plan
    y = ep.displacement(forces)
    peak = float(np.abs(y).max())
    if peak > unc:  # cannot happen at the optimum; guards against a failed solve all the same
        forces, y, peak = np.zeros(episode_steps), ep.y_unc, unc
    lower = max(pre, _dual_bound(ep, d, lam, force_max))
    return ClairvoyantBound(
        improvement_pct=_pct(peak, unc), peak_displacement=peak, forces=forces, displacement=y,
        lower_bound=lower, gap=peak - lower, iterations=int(res.nit), solve_time_s=solve_s,
        status=f"{res.solver}: {res.message}", **common,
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
class TunedLQR:
    """The tuned LQR: the best LQR weight (or doing nothing) on the tuning record, a causal baseline.

    Attributes:
        improvement_pct, peak_displacement [m], uncontrolled_peak [m], peak_force [N]: of the
            chosen candidate on the tuning record.
        r_weight: the chosen LQR weight; None when doing nothing wins.
        gain: (2n,) the chosen LQR gain; None when doing nothing wins.
        table: every candidate tried (do nothing first, then the weights in increasing order).
        delay_steps: the delay in control steps.
        force: the command mode of every candidate, ``"levels"`` (rounded to the env's force
            levels) or ``"continuous"`` (the LQR force clipped to ±force_max).
    """

    improvement_pct: float
    peak_displacement: float
    uncontrolled_peak: float
    peak_force: float
    r_weight: float | None
    gain: np.ndarray | None
    table: tuple[LQRScore, ...]
    delay_steps: int
    force: str = "levels"

    def __post_init__(self):
        _check_force(self.force, "TunedLQR")
        if self.gain is not None:
            object.__setattr__(self, "gain", _read_only(self.gain))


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
    structure: Structure,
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

    ``force``: ``"levels"`` (the LQR force rounded to the env's force levels, the default) or
    ``"continuous"`` (the LQR force clipped to ±force_max, applied as it is).
    For a held-out score pass the weight tuned on another record (``tuned_lqr(...).r_weight``).
    ``env_kw`` overrides fields of ``env_config`` (default :class:`EnvConfig`), e.g. ``episode_steps``;
    ``d_max_steps`` is raised to the delay when needed.
    """
    return _Scorer(structure, motion, delay_s, env_config, env_kw, q_weights, force)(r_weight)


def tuned_lqr(
    structure: Structure,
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
    float64 (:class:`LQRScore`). ``env_kw`` overrides fields of ``env_config``. ``force``:
    ``"levels"`` (the LQR force rounded to the env's force levels, the default) or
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
    return TunedLQR(
        improvement_pct=best.improvement_pct, peak_displacement=best.peak_displacement,
        uncontrolled_peak=best.uncontrolled_peak, peak_force=best.peak_force, r_weight=best.r_weight,
        gain=best.gain, table=tuple(table), delay_steps=scorer.delay, force=scorer.force,
    )


# The names before the tuned LQR was called what it is (a baseline, not a bound): kept for one
# release, each use warns with the new name.
_RENAMED = {"causal_bound": "tuned_lqr", "CausalBound": "TunedLQR"}

__getattr__ = module_getattr(__name__, globals(), _RENAMED, "the tuned LQR is a baseline, not a bound")
