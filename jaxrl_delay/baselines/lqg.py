"""Model-based controllers without learning: discrete-time LQR and LQG, each with the exact delay predictor.

Two design rules share one Riccati solve (:func:`riccati_gain`) and one plant
(:class:`~jaxrl_delay.physics.plant.Plant`):

* the paper's LQR on a single-device plant, the monitored floor weighed (:func:`lqr_gain`,
  :func:`make_lqr`), rolled out in the JAX env with full state feedback (:func:`lqr_policy_rollout`);
* the benchmark's LQG (H2) on chosen sensors (:func:`make_lqg`) for a multi-device plant, whose
  full-state, noise-free case is its LQR (:func:`make_full_state_lqr`); these run on the host in
  :func:`~jaxrl_delay.physics.response.simulate_building`.

The monitored-floor LQR
=======================

Design
------
The gain comes from the exact zero-order-hold model of one control step,
``x[k+1] = phi x[k] + gamma_f f[k]`` (:func:`jaxrl_delay.physics.response.discretise` at ``control_dt``),
and the discrete algebraic Riccati equation (``scipy.linalg.solve_discrete_are``)::

    minimise  sum_k  x[k]^T Q x[k] + R f[k]^2,       f[k] = -K x[k],
    K = (R + gamma_f^T P gamma_f)^{-1} gamma_f^T P phi.

Weights. The reward normalises the monitored floor's displacement and velocity by their
uncontrolled peaks ``u_max`` and ``v_max``. The gain must not depend on the record, so the LQR
uses the structure's own scales instead: a reference displacement ``u_ref``, the velocity
``omega_1 u_ref`` of the fundamental mode at that amplitude (for the narrow-band response of a
lightly damped structure ``v_max ~ omega_1 u_max``), and the force ``k_ref u_ref`` that holds
the monitored floor statically at ``u_ref``. Here ``k_ref = 1 / (e_m^T K^{-1} L)`` is the static
stiffness seen from the actuator at the monitored floor, and is ``k`` for an SDOF. The cost per step::

    q_u (u_m / u_ref)^2 + q_v (v_m / (omega_1 u_ref))^2 + r (f / (k_ref u_ref))^2

is dimensionless, and ``u_ref`` cancels out of the gain. So::

    Q = k_ref^2 (q_u e_u e_u^T + q_v / omega_1^2 e_v e_v^T),     R = r.

For an SDOF this is ``Q = k diag(q_u k, q_v m)``: twice the potential and kinetic energy, times
``k``. ``r`` is then the price of a force equal to the static stiffness force ``k u``, relative to
the displacement ``u`` itself. Only the monitored floor is weighted, for an MDOF structure too. A
shear building's roof moves in every mode, so ``(phi, Q)`` is detectable and the Riccati solution
stabilises the structure. A structure for which that fails makes scipy raise.

Default ``r`` (:data:`DEFAULT_R_WEIGHT` = 1): on ``paper_matched`` under Lucerne 260 at zero
delay the unsaturated, unquantised LQR force then peaks at 8.2 kN. That is of the order of
``EnvConfig().force_max`` = 10 kN, so with the default action set the LQR never saturates at zero
delay. For comparison, r = 0.3 gives 10.1 kN and r = 10 gives 5.5 kN. ``tests/test_lqr.py`` checks
this figure.

Rollout
-------
:func:`lqr_policy_rollout` runs one episode of the JAX environment with full state feedback. The
LQR force, clipped to ``force_max``, is commanded as the nearest of the env's force levels
(``force="levels"``, the learners' action set) or as it is (``"continuous"``, by :func:`step_force`,
which keeps the env's own delay line, plant, reward and info); see :data:`FORCE_MODES`.

With a delay of ``d`` steps the command issued now acts ``d`` steps later, so with
``predictor=True`` the controller commands ``-K x_hat``, the state predicted through the ``d``
commands already in the delay line with zero ground motion (the future earthquake is unknown)::

    x_hat = phi^d x + sum_{j<d} phi^(d-1-j) gamma_f p_j        (p_j acts j+1 steps from now)

the exact state ``d`` steps ahead when the ground is still (``predictor=False``: ``-K x``). The
prediction is the env's own (:meth:`jaxrl_delay.envs.structural.Env.predicted_state`, operators
built per delay into the params in float64), so one program serves every delay and vmaps over
params with different delays.

The benchmark's LQG
===================
Units are SI: displacement [m], acceleration [m/s^2], force [N], time [s]; the controllers run in
:func:`~jaxrl_delay.physics.response.simulate_building` (see its module for what the controller
sees at each step).

Design model
------------
The building's exact model over one control step ``dt`` with the device forces held and the
ground acceleration linear between the control samples::

    x[k+1] = phi x[k] + gamma_f f[k] + gamma_g0 ag[k] + gamma_g1 ag[k+1]

(the simulated plant's ground is linear between the record's samples, which are finer for some
records: a small model error the filter absorbs). A pure delay of ``d`` steps is modelled exactly by appending the ``d``
commands in flight, which the controller knows, to the state::

    z[k] = [x[k], c[k-d], ..., c[k-1]],   f[k] = c[k-d] (the force held over step k),
    z[k+1] = phi_a z[k] + gamma_a c[k].

With ``d = 0``, ``z = x`` and ``f = c``. The LQR gain acts on ``z``: it is the exact
predictor-based state feedback (equal to the delay-free gain applied to the state predicted
``d`` steps ahead through the commands in flight).

Weights (the design rule, :class:`LQGDesign`)
---------------------------------------------
The cost per step is ``sum_i w_i q_i[k]^2 + r sum_j (c_j[k] / cap_j)^2`` over

* the story drift ratios ``d_i / h_i`` of every story and
* the absolute accelerations of every floor (which depend on the force),

with each kind's responses scaled so that their summed uncontrolled mean square is 1 under
white ground-acceleration samples, linear between them (discrete Lyapunov equation on the design
model); each kind then carries ``drift_weight`` or ``acceleration_weight`` (default 1 and 1).
That makes the kinds commensurate and independent of any record, and keeps the physical shape
within a kind (the stories that drift more weigh more).

``r`` (the force price): ``r_weight`` when given; otherwise chosen by :func:`choose_r_weight` so
that the delay-free, full-state, unclipped LQR's largest force over its cap, on the project's
default synthetic motion (:func:`~jaxrl_delay.physics.ground_motion.default_motion`:
Clough-Penzien, PGA 0.725 g, 48 s; not a scored record), equals ``peak_force_fraction``
(default 1: a strong design motion just reaches the caps, so weaker records stay below them and
stronger ones saturate, the clipped-optimal regime). The root is found by Brent's method on
log10 r, deterministically. The rule is applied once per building and control step at delay 0,
so controllers for different delays share one r and differ only in how they handle the delay.

Filter
------
A steady-state Kalman filter on the chosen sensors (``scipy.linalg.solve_discrete_are``). The
ground acceleration samples ag[k] are the process noise, white with RMS ``ground_rms``
[m/s^2] (default 1.0 m/s^2, about 0.1 g). Because ag[k+1] enters x[k+1], the filter runs on the
shifted state ``xs[k] = x[k] - gamma_g1 ag[k]`` (the first-order-hold form of
``scipy.signal.cont2discrete``), for which the noise is white::

    xs[k+1] = phi xs[k] + gamma_f f[k] + gamma_w ag[k],   gamma_w = gamma_g0 + phi gamma_g1,
    y[k] = C xs[k] + D f(t_k^-) + (C gamma_g1 + F) ag[k] + v[k],

so the process noise and the measurement noise share ag[k] and are correlated (handled exactly
by the Riccati equation's cross term); the estimate is x[k|k] = xs[k|k] + gamma_g1 ag[k|k].

Measurement noise: each sensor's own noise RMS where it has one; for a noise-free sensor a
regulariser, ``sensor_noise_fraction`` (default 0.01) times that sensor's uncontrolled
stationary RMS under the design ground noise. The commands in flight are known, so their part
of the augmented filter is exact (zero covariance) and only ``x`` is estimated. The controller
uses the current estimate x[k|k] (it has y[k] before it commands), and clips the command to the
caps (clipped-optimal).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg
import scipy.optimize

from ..envs.structural import Env, EnvConfig, EnvParams, prediction_operators
from ..physics.ground_motion import GroundMotion, default_motion
from ..physics.plant import Plant, check_number
from ..physics.response import StepModel, check_delay_steps, discretise, ground_windows, recurse, substeps_for
from ..physics.sensors import Sensors, measurement_matrices, measurement_noise_rms

__all__ = [
    "DEFAULT_R_WEIGHT",
    "FORCE_MODES",
    "LQRController",
    "lqr_weights",
    "lqr_gain",
    "make_lqr",
    "predict_state",
    "step_force",
    "make_rollout",
    "lqr_policy_rollout",
    "riccati_gain",
    "LQGDesign",
    "StateFeedbackDesign",
    "KalmanFilter",
    "FullStateLQRController",
    "LQGController",
    "design_model",
    "response_weights",
    "lqr_design",
    "choose_r_weight",
    "kalman_filter",
    "make_full_state_lqr",
    "make_lqg",
]


def riccati_gain(phi, gamma, q, r, s=None):
    """(gain, P) of the discrete LQR ``min sum x^T q x + 2 x^T s u + u^T r u`` on
    ``x' = phi x + gamma u``: ``u = -gain x``, P the Riccati solution (``s`` None: no cross term)."""
    p = scipy.linalg.solve_discrete_are(phi, gamma, q, r, s=s)
    rhs = gamma.T @ p @ phi
    return np.linalg.solve(r + gamma.T @ p @ gamma, rhs if s is None else rhs + s.T), p


# --------------------------------------------------------------------------------------
# The monitored-floor LQR of a single-device plant
# --------------------------------------------------------------------------------------

# Dimensionless force weight r (see the module docstring).
DEFAULT_R_WEIGHT = 1.0

# How the LQR force becomes the command (see "Rollout" in the module docstring): rounded to the
# nearest of the env's force levels, or clipped to +-force_max and applied as it is.
FORCE_MODES = ("levels", "continuous")


def _check_force(force, where: str) -> str:
    if force not in FORCE_MODES:
        raise ValueError(f"{where}: force must be one of {FORCE_MODES}, got {force!r}")
    return force


@dataclasses.dataclass(frozen=True)
class LQRController:
    """A state-feedback law ``f = -gain @ x_hat`` with its prediction model.

    Attributes:
        gain: (2n,) [N per state unit: N/m for displacements, N s/m for velocities].
        phi: (2n, 2n) one control step's state transition (float64).
        gamma_f: (2n,) one control step's response to a held unit force [per N] (float64).
        force_max: saturation [N].
        force: ``"levels"`` (the clipped force rounded to the nearest env force level) or
            ``"continuous"`` (the clipped force itself); see :data:`FORCE_MODES`.
    """

    gain: np.ndarray
    phi: np.ndarray
    gamma_f: np.ndarray
    force_max: float
    force: str = "levels"

    def __post_init__(self):
        for name in ("gain", "phi", "gamma_f"):
            value = np.array(getattr(self, name), dtype=np.float64, copy=True)
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        n2 = self.phi.shape[0]
        if self.phi.shape != (n2, n2) or self.gain.shape != (n2,) or self.gamma_f.shape != (n2,):
            raise ValueError(
                f"LQRController: need gain (2n,), phi (2n, 2n), gamma_f (2n,); got "
                f"{self.gain.shape}, {self.phi.shape}, {self.gamma_f.shape}"
            )
        object.__setattr__(self, "force_max", check_number("LQRController.force_max [N]", self.force_max, allow_zero=True))
        _check_force(self.force, "LQRController")

    @property
    def closed_loop(self) -> np.ndarray:
        """phi - gamma_f gain^T, the delay-free closed-loop transition."""
        return self.phi - np.outer(self.gamma_f, self.gain)

    @property
    def spectral_radius(self) -> float:
        return float(np.abs(np.linalg.eigvals(self.closed_loop)).max())


def lqr_weights(structure: Plant, q_weights: Sequence[float] = (1.0, 1.0), r_weight: float | None = None):
    """The (Q, R) of the module docstring: Q (2n, 2n) [N^2/m^2, N^2 s^2/m^2], R [-]."""
    q_u, q_v = (float(q) for q in q_weights)
    r = DEFAULT_R_WEIGHT if r_weight is None else check_number("lqr.r_weight", r_weight)
    if not (math.isfinite(q_u) and math.isfinite(q_v) and q_u >= 0 and q_v >= 0 and q_u + q_v > 0):
        raise ValueError(f"lqr.q_weights: need two non-negative weights, not both zero, got {q_weights!r}")
    n = structure.n_dof
    m = structure.monitored
    flex = np.linalg.solve(structure.stiffness, structure.actuator)[m]
    if not flex > 0:
        raise ValueError(
            "lqr: the actuator does not push the monitored floor statically in its own direction "
            f"(flexibility {flex!r}); the weights' reference stiffness is undefined"
        )
    k_ref = 1.0 / flex
    omega_1 = float(structure.natural_frequencies[0])
    q = np.zeros((2 * n, 2 * n))
    q[m, m] = q_u * k_ref**2
    q[n + m, n + m] = q_v * k_ref**2 / omega_1**2
    return q, r


def lqr_gain(
    structure: Plant,
    control_dt: float,
    q_weights: Sequence[float] = (1.0, 1.0),
    r_weight: float | None = None,
    interpolation: str = "linear",
) -> np.ndarray:
    """Discrete LQR gain K (2n,) with ``f = -K x`` on the exact model of one control step.

    ``interpolation`` only affects the ground-motion terms of the model, not ``phi`` or
    ``gamma_f``. It is accepted so callers can pass the env's setting through.
    """
    model = discretise(structure, control_dt, 1, interpolation)
    q, r = lqr_weights(structure, q_weights, r_weight)
    # The one device's column as a strided view: the layout picks NumPy's matmul loop, and this one
    # gives the float64 bits the gain has always had.
    b = np.repeat(model.gamma_f, 2, axis=1)[:, :1]
    gain, _ = riccati_gain(model.phi, b, q, np.array([[r]]))
    return gain[0]


def make_lqr(structure: Plant, env_config: EnvConfig, *, force: str = "levels", **kw) -> LQRController:
    """An LQR controller for ``structure`` at ``env_config``'s control step and force limit.

    ``force`` is the command mode (:data:`FORCE_MODES`): ``"levels"`` rounds the clipped LQR
    force to the nearest of ``env_config.levels``, ``"continuous"`` commands the clipped force
    itself. Either way ``force_max`` is the largest |level|. ``kw`` goes to :func:`lqr_gain`
    (``q_weights``, ``r_weight``, ``interpolation``; the last defaults to the env's
    ``ground_interpolation``).
    """
    _check_force(force, "make_lqr")
    kw.setdefault("interpolation", env_config.ground_interpolation)
    gain = lqr_gain(structure, env_config.control_dt, **kw)
    model = discretise(structure, env_config.control_dt, 1, kw["interpolation"])
    force_max = float(np.abs(env_config.levels).max())
    return LQRController(gain=gain, phi=model.phi, gamma_f=model.gamma_f[:, 0], force_max=force_max, force=force)


# --------------------------------------------------------------------------------------
# Prediction and rollout (JAX)
# --------------------------------------------------------------------------------------


def predict_state(x, pending, phi, gamma_f, delay, d_max: int):
    """State ``delay`` steps ahead of ``x`` after the ``pending`` commands, with no ground motion.

    ``pending`` (d_max,): entry j acts during the (j+1)-th step from now (as
    :func:`jaxrl_delay.envs.delay.pending` returns it); entries j >= delay are ignored. Host-side
    (``delay`` concrete), with the operators the env builds into its params
    (:func:`jaxrl_delay.envs.structural.prediction_operators`); inside a rollout use
    :meth:`jaxrl_delay.envs.structural.Env.predicted_state`.
    """
    phi_d, g = prediction_operators(phi, gamma_f, int(delay), d_max)
    return phi_d @ np.asarray(x, np.float64) + np.asarray(pending, np.float64) @ g


def step_force(env: Env, state, force, params: EnvParams):
    """``env.step`` with the commanded force ``force`` [N] instead of an action index.

    The env looks the command up as ``params.force_levels[action]``; here every level is replaced
    by ``force`` and action 0 is taken, so the delay line, the plant, the reward and the info are
    the env's own. A continuous-action env gets ``force / force_max`` as its action (it commands
    ``clip(a, -1, 1) * force_max``); ``force`` is applied as given (clip it first), also in a
    residual env, whose base law is switched off here.
    """
    if env.action_dim:  # a continuous env takes the force as a fraction of its cap
        fraction = force / jnp.maximum(params.force_caps, jnp.finfo(params.force_caps.dtype).tiny)
        params = params.replace(base_gain=jnp.zeros_like(params.base_gain))
        return env.step(None, state, jnp.reshape(fraction, (env.action_dim,)), params)
    levels = jnp.full_like(params.force_levels, force)
    return env.step(None, state, 0, params.replace(force_levels=levels))


def make_rollout(env: Env, controller: LQRController, predictor: bool = True, force: str | None = None):
    """A pure JAX function ``params -> info histories`` (each (T, ...)) for one episode, jittable and
    vmappable over params (different delays too); ``force`` (default ``controller.force``): :data:`FORCE_MODES`."""
    predictor = bool(predictor)
    mode = _check_force(controller.force if force is None else force, "make_rollout")

    def rollout(params: EnvParams):
        dtype = params.phi.dtype
        gain = jnp.asarray(controller.gain, dtype)
        levels = params.force_levels
        f_max = jnp.asarray(controller.force_max, dtype)
        _, state = env.reset(jax.random.PRNGKey(0), params)

        def body(state, _):
            # The predictor is the env's own (the plant's exact model, built into params).
            x = env.predicted_state(state.x, state.line, params) if predictor else state.x
            command = jnp.clip(-gain @ x, -f_max, f_max)
            if mode == "continuous":
                _, state, _, _, _, info = step_force(env, state, command, params)
            else:
                action = jnp.argmin(jnp.abs(levels - command))
                _, state, _, _, _, info = env.step(None, state, action, params)
            return state, info

        _, info = jax.lax.scan(body, state, None, length=env.episode_steps)
        return info

    return rollout


def lqr_policy_rollout(env: Env, params: EnvParams, controller: LQRController, predictor: bool = True,
                       force: str | None = None) -> dict:
    """One episode under the LQR law (:func:`make_rollout`); numpy histories (T, ...) with env.step's info keys.

    Params stacked along a leading run axis (e.g. :func:`jaxrl_delay.envs.structural.stack_params`)
    run in one vmapped call and give (R, T, ...).
    """
    fn = make_rollout(env, controller, predictor, force)
    batched = np.ndim(params.delay) == 1
    if np.ndim(params.delay) > 1:
        raise ValueError(
            f"lqr_policy_rollout: params.delay must be a scalar or 1-D, got shape {np.shape(params.delay)}"
        )
    fn = jax.jit(jax.vmap(fn) if batched else fn)
    info = fn(params)
    return {k: np.asarray(v) for k, v in info.items()}

# --------------------------------------------------------------------------------------
# The benchmark's LQG (and its full-state LQR) on a multi-device plant
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class LQGDesign:
    """The design rule's settings (see the module docstring).

    Attributes:
        drift_weight: weight of the story drift ratios [-].
        acceleration_weight: weight of the absolute floor accelerations [-].
        r_weight: the force price r [-]; ``None`` picks it by :func:`choose_r_weight`.
        peak_force_fraction: the rule's target: the delay-free unclipped LQR's largest
            ``|f_j| / cap_j`` on ``design_motion`` [-].
        design_motion: the rule's motion; ``None`` is the project's default synthetic motion.
        ground_rms: RMS of the filter's white ground acceleration [m/s^2].
        sensor_noise_fraction: the filter's noise on a noise-free sensor, as a fraction of the
            sensor's uncontrolled stationary RMS [-].
    """

    drift_weight: float = 1.0
    acceleration_weight: float = 1.0
    r_weight: float | None = None
    peak_force_fraction: float = 1.0
    design_motion: GroundMotion | None = None
    ground_rms: float = 1.0
    sensor_noise_fraction: float = 0.01

    def __post_init__(self):
        drift = check_number("design.drift_weight", self.drift_weight, allow_zero=True)
        acceleration = check_number("design.acceleration_weight", self.acceleration_weight, allow_zero=True)
        if drift + acceleration == 0:
            raise ValueError(
                f"design: drift_weight and acceleration_weight must not both be 0, got {drift!r}, {acceleration!r}"
            )
        object.__setattr__(self, "drift_weight", drift)
        object.__setattr__(self, "acceleration_weight", acceleration)
        if self.r_weight is not None:
            object.__setattr__(self, "r_weight", check_number("design.r_weight", self.r_weight))
        for field in ("peak_force_fraction", "ground_rms", "sensor_noise_fraction"):
            object.__setattr__(self, field, check_number(f"design.{field}", getattr(self, field)))
        if self.design_motion is not None and not isinstance(self.design_motion, GroundMotion):
            raise ValueError(f"design.design_motion: must be a GroundMotion or None, got {self.design_motion!r}")


# --------------------------------------------------------------------------------------
# Design model and weights
# --------------------------------------------------------------------------------------


def design_model(building: Plant, control_dt: float) -> StepModel:
    """The design model of the module docstring: the plant's exact step of ``control_dt`` [s]."""
    return discretise(building, control_dt)


def _uncontrolled_covariance(model: StepModel) -> np.ndarray:
    """Stationary covariance of x under unit-variance white ground acceleration, no control.

    x = xs + gamma_g1 ag with ag[k] independent of xs[k] (which holds only earlier samples).
    """
    shifted = scipy.linalg.solve_discrete_lyapunov(model.phi, np.outer(model.gamma_w, model.gamma_w))
    return shifted + np.outer(model.gamma_g1, model.gamma_g1)


def response_weights(building: Plant, control_dt: float, design: LQGDesign = LQGDesign()):
    """The weighted responses: (H_x (n_r, 2n), H_f (n_r, n_devices), weights (n_r,)).

    Responses ``q = H_x x + H_f f``: the n story drift ratios [-], then the n absolute floor
    accelerations [m/s^2]; ``weights`` [1/unit^2] as in the module docstring.
    """
    n = building.n_floors
    a, b, _ = building.state_space()
    drift_ratio = np.hstack([building.interstory_drift_matrix() / building.story_heights[:, None], np.zeros((n, n))])
    h_x = np.vstack([drift_ratio, a[n:]])
    h_f = np.vstack([np.zeros((n, building.n_devices)), b[n:]])
    sigma = _uncontrolled_covariance(design_model(building, control_dt))
    mean_square = np.einsum("ij,jk,ik->i", h_x, sigma, h_x)
    weights = np.concatenate(
        [
            np.full(n, design.drift_weight / mean_square[:n].sum()),
            np.full(n, design.acceleration_weight / mean_square[n:].sum()),
        ]
    )
    return h_x, h_f, weights


def _augmented(model: StepModel, delay: int):
    """(phi_a, gamma_a, force_from_z, force_from_c): z' = phi_a z + gamma_a c, f = force_from_z z + force_from_c c."""
    n_x, n_dev = model.gamma_f.shape
    if delay == 0:
        return model.phi, model.gamma_f, np.zeros((n_dev, n_x)), np.eye(n_dev)
    n_z = n_x + delay * n_dev
    phi_a = np.zeros((n_z, n_z))
    phi_a[:n_x, :n_x] = model.phi
    phi_a[:n_x, n_x : n_x + n_dev] = model.gamma_f
    # The queue moves one slot towards the plant each step; the newest command enters at the back.
    phi_a[n_x : n_z - n_dev, n_x + n_dev :] = np.eye((delay - 1) * n_dev)
    gamma_a = np.zeros((n_z, n_dev))
    gamma_a[n_z - n_dev :] = np.eye(n_dev)
    force_from_z = np.zeros((n_dev, n_z))
    force_from_z[:, n_x : n_x + n_dev] = np.eye(n_dev)
    return phi_a, gamma_a, force_from_z, np.zeros((n_dev, n_dev))


# --------------------------------------------------------------------------------------
# LQR
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class StateFeedbackDesign:
    """The LQR on the delay-augmented model: c = -gain @ z.

    gain (n_devices, n_z) [N per state unit]; riccati P (n_z, n_z); the cost
    ``z^T q z + 2 z^T s c + c^T r c`` per step; phi (n_z, n_z), gamma (n_z, n_devices);
    delay_steps; r_weight the force price used.
    """

    gain: np.ndarray
    riccati: np.ndarray
    q: np.ndarray
    s: np.ndarray
    r: np.ndarray
    phi: np.ndarray
    gamma: np.ndarray
    delay_steps: int
    r_weight: float

    @property
    def closed_loop(self) -> np.ndarray:
        return self.phi - self.gamma @ self.gain

    @property
    def spectral_radius(self) -> float:
        return float(np.abs(np.linalg.eigvals(self.closed_loop)).max())


def lqr_design(
    building: Plant, control_dt: float, delay_steps: int = 0, design: LQGDesign = LQGDesign(),
    r_weight: float | None = None,
) -> StateFeedbackDesign:
    """The discrete LQR at ``control_dt`` [s] for a pure delay of ``delay_steps`` steps.

    ``r_weight`` (or ``design.r_weight``) is the force price; one of them must be given (see
    :func:`choose_r_weight` for the rule).
    """
    delay = check_delay_steps(delay_steps)
    r_weight = design.r_weight if r_weight is None else check_number("r_weight", r_weight)
    if r_weight is None:
        raise ValueError("lqr_design: r_weight is None; give it or use choose_r_weight / make_full_state_lqr")
    model = design_model(building, control_dt)
    phi_a, gamma_a, force_from_z, force_from_c = _augmented(model, delay)
    h_x, h_f, weights = response_weights(building, control_dt, design)
    n_x = model.phi.shape[0]
    h_z = np.hstack([h_x, np.zeros((h_x.shape[0], phi_a.shape[0] - n_x))]) + h_f @ force_from_z
    h_c = h_f @ force_from_c
    q = h_z.T @ (weights[:, None] * h_z)
    s = h_z.T @ (weights[:, None] * h_c)
    r = h_c.T @ (weights[:, None] * h_c) + r_weight * np.diag(1.0 / building.force_caps**2)
    q, r = 0.5 * (q + q.T), 0.5 * (r + r.T)
    gain, p = riccati_gain(phi_a, gamma_a, q, r, s=s)
    return StateFeedbackDesign(gain, p, q, s, r, phi_a, gamma_a, delay, float(r_weight))


def _peak_force_ratio(building: Plant, control_dt: float, design: LQGDesign, r_weight: float,
                      windows: np.ndarray, substeps: int) -> float:
    feedback = lqr_design(building, control_dt, 0, design, r_weight)
    plant = discretise(building, control_dt, substeps)
    closed = plant.phi - plant.gamma_f @ feedback.gain
    states = recurse(closed, windows @ plant.gamma_g.T)
    return float(np.max(np.abs(states @ feedback.gain.T) / building.force_caps))


def choose_r_weight(building: Plant, control_dt: float, design: LQGDesign = LQGDesign()) -> float:
    """The force price r of the rule: the delay-free, full-state, unclipped LQR's largest
    ``|f_j| / cap_j`` over ``design.design_motion`` (default: the project's default synthetic
    motion) equals ``design.peak_force_fraction``. Brent's method on log10 r in [-8, 8]."""
    motion = default_motion() if design.design_motion is None else design.design_motion
    substeps = substeps_for(motion.dt, control_dt)
    windows = ground_windows(motion, control_dt, substeps)
    target = design.peak_force_fraction

    def excess(log_r: float) -> float:
        ratio = _peak_force_ratio(building, control_dt, design, 10.0**log_r, windows, substeps)
        return math.log(ratio / target)

    low, high = -8.0, 8.0
    if excess(low) < 0 or excess(high) > 0:
        raise ValueError(
            f"design.peak_force_fraction: {target!r} is not reached for r in [1e{low:g}, 1e{high:g}] "
            f"on {building.name!r}"
        )
    return 10.0 ** scipy.optimize.brentq(excess, low, high, xtol=1e-6)


def _resolved(building: Plant, control_dt: float, design: LQGDesign) -> LQGDesign:
    if design.r_weight is not None:
        return design
    return dataclasses.replace(design, r_weight=choose_r_weight(building, control_dt, design))


# --------------------------------------------------------------------------------------
# Kalman filter
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class KalmanFilter:
    """Steady-state filter of the shifted state xs from ``y = C x + D f(t_k^-) + F ag + v``.

    With the innovation nu = y - C xs[k|k-1] - D f(t_k^-): gain L (2n, n_y), xs[k|k] =
    xs[k|k-1] + L nu; disturbance_gain (n_y,), the ground estimate ag[k|k] = disturbance_gain
    @ nu; covariance: the prior covariance of xs (2n, 2n); innovation_covariance (n_y, n_y);
    the measurement matrices c, d, f (of x, as :func:`measurement_matrices` gives them);
    shifted_f = C gamma_g1 + F, the ground's feedthrough for xs; noise_rms (n_y,) the
    measurement noise the design assumed.
    """

    gain: np.ndarray
    disturbance_gain: np.ndarray
    covariance: np.ndarray
    innovation_covariance: np.ndarray
    c: np.ndarray
    d: np.ndarray
    f: np.ndarray
    shifted_f: np.ndarray
    noise_rms: np.ndarray


def kalman_filter(building: Plant, sensors: Sensors, control_dt: float,
                  design: LQGDesign = LQGDesign()) -> KalmanFilter:
    """The steady-state Kalman filter of the module docstring for ``sensors`` at ``control_dt`` [s]."""
    model = design_model(building, control_dt)
    c, d, f = measurement_matrices(building, sensors)
    ground_var = design.ground_rms**2
    uncontrolled = ground_var * _uncontrolled_covariance(model)
    sensor_rms = np.sqrt(np.einsum("ij,jk,ik->i", c, uncontrolled, c) + ground_var * f**2)
    noise_rms = measurement_noise_rms(building, sensors)
    noise_rms = np.where(noise_rms > 0, noise_rms, design.sensor_noise_fraction * sensor_rms)
    if np.any(noise_rms <= 0):
        raise ValueError(
            f"sensors: a noise-free sensor with no uncontrolled response cannot be regularised, "
            f"noise RMS {noise_rms.tolist()}"
        )
    shifted_f = c @ model.gamma_g1 + f
    process = ground_var * np.outer(model.gamma_w, model.gamma_w)
    cross = ground_var * np.outer(model.gamma_w, shifted_f)
    noise = ground_var * np.outer(shifted_f, shifted_f) + np.diag(noise_rms**2)
    p = scipy.linalg.solve_discrete_are(model.phi.T, c.T, process, noise, s=cross)
    innovation = c @ p @ c.T + noise
    innovation = 0.5 * (innovation + innovation.T)
    gain = np.linalg.solve(innovation, c @ p).T
    disturbance_gain = ground_var * np.linalg.solve(innovation, shifted_f)
    return KalmanFilter(gain, disturbance_gain, p, innovation, c, d, f, shifted_f, noise_rms)


# --------------------------------------------------------------------------------------
# Controllers
# --------------------------------------------------------------------------------------


class _DelayedFeedback:
    """``clip(-gain @ [x, commands in flight], -caps, caps)`` with the commands in flight kept.

    ``queue[0]`` is the command held over the current step once ``d >= 1``.
    """

    def __init__(self, feedback: StateFeedbackDesign, force_caps: np.ndarray):
        self.feedback = feedback
        self.force_caps = np.asarray(force_caps, dtype=np.float64)
        self.n_state = feedback.phi.shape[0] - feedback.delay_steps * self.force_caps.size

    def reset(self) -> None:
        self._queue = np.zeros((self.feedback.delay_steps, self.force_caps.size))

    def _feedback(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the clipped command for state ``x``, the force held over this step) [N]."""
        z = np.concatenate([x, self._queue.ravel()])
        command = np.clip(-self.feedback.gain @ z, -self.force_caps, self.force_caps)
        if self.feedback.delay_steps == 0:
            return command, command
        held = self._queue[0].copy()
        self._queue = np.vstack([self._queue[1:], command[None]])
        return command, held

    def _checked(self, y, size: int) -> np.ndarray:
        y = np.asarray(y, dtype=np.float64)
        if y.shape != (size,):
            raise ValueError(f"{type(self).__name__}.command: y must have shape ({size},), got {y.shape}")
        return y


class FullStateLQRController(_DelayedFeedback):
    """Full-state LQR with the exact predictor through the delay line.

    Measures the state x = [u, u'] exactly (``Sensors.full_state()``); commands
    ``clip(-gain @ [x, commands in flight], -caps, caps)``.
    """

    def __init__(self, feedback: StateFeedbackDesign, force_caps: np.ndarray):
        super().__init__(feedback, force_caps)
        self.reset()

    @property
    def sensors(self) -> Sensors:
        return Sensors.full_state()

    def command(self, y: np.ndarray) -> np.ndarray:
        return self._feedback(self._checked(y, self.n_state))[0]


class LQGController(_DelayedFeedback):
    """LQR on the Kalman filter's current estimate, with the delay line in the model.

    After each ``command``, ``estimate`` is x[k|k] (2n,). The prior it keeps is of the shifted
    state xs (see the module docstring).
    """

    def __init__(self, feedback: StateFeedbackDesign, kalman: KalmanFilter, model: StepModel,
                 force_caps: np.ndarray, sensors: Sensors):
        super().__init__(feedback, force_caps)
        self.kalman, self.model, self.sensors = kalman, model, sensors
        self._gamma_w = model.gamma_w
        self.reset()

    def reset(self) -> None:
        super().reset()
        n_x, n_dev = self.model.gamma_f.shape
        self._prior = np.zeros(n_x)
        self._force_before = np.zeros(n_dev)
        self.estimate = np.zeros(n_x)

    def command(self, y: np.ndarray) -> np.ndarray:
        kf = self.kalman
        y = self._checked(y, kf.c.shape[0])
        innovation = y - kf.c @ self._prior - kf.d @ self._force_before
        shifted = self._prior + kf.gain @ innovation
        ground = kf.disturbance_gain @ innovation
        self.estimate = shifted + self.model.gamma_g1 * ground
        command, held = self._feedback(self.estimate)
        self._prior = self.model.phi @ shifted + self.model.gamma_f @ held + self._gamma_w * ground
        self._force_before = held
        return command


def make_full_state_lqr(building: Plant, control_dt: float = 0.01, delay_steps: int = 0,
                        design: LQGDesign = LQGDesign()) -> FullStateLQRController:
    """The full-state LQR with the predictor for a pure delay of ``delay_steps`` control steps."""
    design = _resolved(building, control_dt, design)
    return FullStateLQRController(lqr_design(building, control_dt, delay_steps, design), building.force_caps)


def make_lqg(building: Plant, sensors: Sensors, control_dt: float = 0.01, delay_steps: int = 0,
             design: LQGDesign = LQGDesign()) -> LQGController:
    """The LQG controller on ``sensors`` for a pure delay of ``delay_steps`` control steps."""
    design = _resolved(building, control_dt, design)
    return LQGController(
        lqr_design(building, control_dt, delay_steps, design),
        kalman_filter(building, sensors, control_dt, design),
        design_model(building, control_dt),
        building.force_caps,
        sensors,
    )
