"""The benchmark's kind of sample controller: discrete-time LQG (H2) for a multi-device building.

Units are SI: displacement [m], acceleration [m/s^2], force [N], time [s]. The building is a
:class:`~jaxrl_delay.physics.buildings.Building`; the controllers run in
:func:`~jaxrl_delay.physics.building_response.simulate_building` (see its module docstring for
what the controller sees at each step).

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

import numpy as np
import scipy.linalg
import scipy.optimize

from ..physics.buildings import Building
from ..physics.building_response import (
    Sensors,
    control_step_model,
    ground_windows,
    measurement_matrices,
    measurement_noise_rms,
    substeps_for,
)
from ..physics.ground_motion import GroundMotion, default_motion
from ..physics.simulation import recurse
from ..physics.structure import discretise_state_space

__all__ = [
    "LQGDesign",
    "DesignModel",
    "StateFeedbackDesign",
    "KalmanFilter",
    "FullStateLQRController",
    "LQGController",
    "design_model",
    "response_weights",
    "lqr_design",
    "choose_r_weight",
    "kalman_filter",
    "make_lqr",
    "make_lqg",
]


def _positive(label: str, value, *, allow_zero: bool = False) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{label}: must be a number, got {value!r}") from None
    if not math.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        raise ValueError(f"{label}: must be finite and {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return number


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
        drift = _positive("design.drift_weight", self.drift_weight, allow_zero=True)
        acceleration = _positive("design.acceleration_weight", self.acceleration_weight, allow_zero=True)
        if drift + acceleration == 0:
            raise ValueError(
                f"design: drift_weight and acceleration_weight must not both be 0, got {drift!r}, {acceleration!r}"
            )
        object.__setattr__(self, "drift_weight", drift)
        object.__setattr__(self, "acceleration_weight", acceleration)
        if self.r_weight is not None:
            object.__setattr__(self, "r_weight", _positive("design.r_weight", self.r_weight))
        for field in ("peak_force_fraction", "ground_rms", "sensor_noise_fraction"):
            object.__setattr__(self, field, _positive(f"design.{field}", getattr(self, field)))
        if self.design_motion is not None and not isinstance(self.design_motion, GroundMotion):
            raise ValueError(f"design.design_motion: must be a GroundMotion or None, got {self.design_motion!r}")


# --------------------------------------------------------------------------------------
# Design model and weights
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class DesignModel:
    """One control step: x' = phi x + gamma_f f + gamma_g0 ag + gamma_g1 ag' (ag linear over the step).

    phi (2n, 2n); gamma_f (2n, n_devices) [per N]; gamma_g0, gamma_g1 (2n,) [per m/s^2];
    control_dt [s].
    """

    control_dt: float
    phi: np.ndarray
    gamma_f: np.ndarray
    gamma_g0: np.ndarray
    gamma_g1: np.ndarray

    @property
    def gamma_w(self) -> np.ndarray:
        """The ground's input to the shifted state xs = x - gamma_g1 ag (see the module docstring)."""
        return self.gamma_g0 + self.phi @ self.gamma_g1


def design_model(building: Building, control_dt: float) -> DesignModel:
    a, b, e = building.state_space()
    model = discretise_state_space(a, b, e, control_dt, "linear")
    return DesignModel(float(control_dt), model.phi, model.gamma_f, model.gamma_g0, model.gamma_g1)


def _uncontrolled_covariance(model: DesignModel) -> np.ndarray:
    """Stationary covariance of x under unit-variance white ground acceleration, no control.

    x = xs + gamma_g1 ag with ag[k] independent of xs[k] (which holds only earlier samples).
    """
    shifted = scipy.linalg.solve_discrete_lyapunov(model.phi, np.outer(model.gamma_w, model.gamma_w))
    return shifted + np.outer(model.gamma_g1, model.gamma_g1)


def response_weights(building: Building, control_dt: float, design: LQGDesign = LQGDesign()):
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


def _delay_steps(value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"delay_steps: must be an integer >= 0, got {value!r}")
    return int(value)


def _augmented(model: DesignModel, delay: int):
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
    building: Building, control_dt: float, delay_steps: int = 0, design: LQGDesign = LQGDesign(),
    r_weight: float | None = None,
) -> StateFeedbackDesign:
    """The discrete LQR at ``control_dt`` [s] for a pure delay of ``delay_steps`` steps.

    ``r_weight`` (or ``design.r_weight``) is the force price; one of them must be given (see
    :func:`choose_r_weight` for the rule).
    """
    delay = _delay_steps(delay_steps)
    r_weight = design.r_weight if r_weight is None else _positive("r_weight", r_weight)
    if r_weight is None:
        raise ValueError("lqr_design: r_weight is None; give it or use choose_r_weight / make_lqr")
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
    p = scipy.linalg.solve_discrete_are(phi_a, gamma_a, q, r, s=s)
    gain = np.linalg.solve(r + gamma_a.T @ p @ gamma_a, gamma_a.T @ p @ phi_a + s.T)
    return StateFeedbackDesign(gain, p, q, s, r, phi_a, gamma_a, delay, float(r_weight))


def _peak_force_ratio(building: Building, control_dt: float, design: LQGDesign, r_weight: float,
                      windows: np.ndarray, substeps: int) -> float:
    feedback = lqr_design(building, control_dt, 0, design, r_weight)
    plant = control_step_model(building, control_dt, substeps)
    closed = plant.phi - plant.gamma_f @ feedback.gain
    states = recurse(closed, windows @ plant.gamma_g.T)
    return float(np.max(np.abs(states @ feedback.gain.T) / building.force_caps))


def choose_r_weight(building: Building, control_dt: float, design: LQGDesign = LQGDesign()) -> float:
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


def _resolved(building: Building, control_dt: float, design: LQGDesign) -> LQGDesign:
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


def kalman_filter(building: Building, sensors: Sensors, control_dt: float,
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


class _CommandQueue:
    """The commands in flight: ``queue[0]`` is held over the current step once ``d >= 1``."""

    def __init__(self, delay: int, n_devices: int):
        self.delay, self.n_devices = delay, n_devices
        self.reset()

    def reset(self):
        self.queue = np.zeros((self.delay, self.n_devices))

    def flat(self) -> np.ndarray:
        return self.queue.ravel()

    def push(self, command: np.ndarray) -> np.ndarray:
        """Enqueue this step's command and return the force held over this step."""
        if self.delay == 0:
            return command
        held = self.queue[0].copy()
        self.queue = np.vstack([self.queue[1:], command[None]])
        return held


class FullStateLQRController:
    """Full-state LQR with the exact predictor through the delay line.

    Measures the state x = [u, u'] exactly (``Sensors.full_state()``); commands
    ``clip(-gain @ [x, commands in flight], -caps, caps)``.
    """

    def __init__(self, feedback: StateFeedbackDesign, force_caps: np.ndarray):
        self.feedback = feedback
        self.force_caps = np.asarray(force_caps, dtype=np.float64)
        self.n_state = feedback.phi.shape[0] - feedback.delay_steps * self.force_caps.size
        self._queue = _CommandQueue(feedback.delay_steps, self.force_caps.size)

    @property
    def sensors(self) -> Sensors:
        return Sensors.full_state()

    def reset(self) -> None:
        self._queue.reset()

    def command(self, y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, dtype=np.float64)
        if y.shape != (self.n_state,):
            raise ValueError(f"FullStateLQRController.command: y must be the full state, shape ({self.n_state},), got {y.shape}")
        z = np.concatenate([y, self._queue.flat()])
        command = np.clip(-self.feedback.gain @ z, -self.force_caps, self.force_caps)
        self._queue.push(command)
        return command


class LQGController:
    """LQR on the Kalman filter's current estimate, with the delay line in the model.

    After each ``command``, ``estimate`` is x[k|k] (2n,). The prior it keeps is of the shifted
    state xs (see the module docstring).
    """

    def __init__(self, feedback: StateFeedbackDesign, kalman: KalmanFilter, model: DesignModel,
                 force_caps: np.ndarray, sensors: Sensors):
        self.feedback, self.kalman, self.model, self.sensors = feedback, kalman, model, sensors
        self.force_caps = np.asarray(force_caps, dtype=np.float64)
        self._queue = _CommandQueue(feedback.delay_steps, self.force_caps.size)
        self._gamma_w = model.gamma_w
        self.reset()

    def reset(self) -> None:
        n_x, n_dev = self.model.gamma_f.shape
        self._queue.reset()
        self._prior = np.zeros(n_x)
        self._force_before = np.zeros(n_dev)
        self.estimate = np.zeros(n_x)

    def command(self, y: np.ndarray) -> np.ndarray:
        kf = self.kalman
        y = np.asarray(y, dtype=np.float64)
        if y.shape != (kf.c.shape[0],):
            raise ValueError(f"LQGController.command: y must have shape ({kf.c.shape[0]},), got {y.shape}")
        innovation = y - kf.c @ self._prior - kf.d @ self._force_before
        shifted = self._prior + kf.gain @ innovation
        ground = kf.disturbance_gain @ innovation
        self.estimate = shifted + self.model.gamma_g1 * ground
        z = np.concatenate([self.estimate, self._queue.flat()])
        command = np.clip(-self.feedback.gain @ z, -self.force_caps, self.force_caps)
        held = self._queue.push(command)
        self._prior = self.model.phi @ shifted + self.model.gamma_f @ held + self._gamma_w * ground
        self._force_before = held
        return command


def make_lqr(building: Building, control_dt: float = 0.01, delay_steps: int = 0,
             design: LQGDesign = LQGDesign()) -> FullStateLQRController:
    """The full-state LQR with the predictor for a pure delay of ``delay_steps`` control steps."""
    design = _resolved(building, control_dt, design)
    return FullStateLQRController(lqr_design(building, control_dt, delay_steps, design), building.force_caps)


def make_lqg(building: Building, sensors: Sensors, control_dt: float = 0.01, delay_steps: int = 0,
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
