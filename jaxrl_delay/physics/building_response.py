"""Closed-loop time-history simulation of a multi-device :class:`~.buildings.Building` (NumPy, float64).

Units are SI: displacement [m] (relative to the ground), velocity [m/s], acceleration [m/s^2],
force [N], time [s].

Plant. ``M u'' + C u' + K u = -M r ag + D f`` with x = [u, u'] (see
:meth:`~.buildings.Building.state_space`), discretised exactly over each control step
(:func:`~.structure.discretise_state_space`): the device forces are held over the step and the
ground acceleration is linear between the record's samples. When the record's sample interval
is finer than the control step, each control step spans ``S`` record samples (``S`` substeps,
as the environment does, :func:`jaxrl_delay.envs.structural.control_model`); otherwise
(``S = 1``) the record is resampled linearly to the control step. Either way the ground is
linear between record samples; only a record step that does not divide the control step is
resampled (linearly) to ``control_dt / S``.

Forces. At control step k (time t_k = k control_dt) the controller returns a command, clipped to
each device's cap. It takes effect ``delay_steps`` steps later (a pure delay; the commands
before the first one are zero), so the force held over step k is the clipped command of step
k - delay_steps. With ``actuator_lag_s = tau`` that delayed command is instead the target of a
first-order actuator, f' = (f_cmd - f) / tau, whose force f is part of the state and is
discretised exactly with the building; f then moves continuously and never leaves the caps.

What the controller sees. ``command(y_k)`` gets the measurement sampled at t_k just before the
step-k force takes effect: ``y_k = C_y x_k + D_y f(t_k^-) + F_y ag_k + noise_k``, where
``f(t_k^-)`` is the force held over step k-1 (zero at k = 0), or the actuator's force with a lag
(continuous, so there is no before/after). ``ag_k`` is the ground acceleration at t_k.

Recorded response (:class:`~.criteria.BuildingResponse`, samples at t_k): floor displacements and
velocities, the absolute floor accelerations with the force acting just after t_k (the one
held over step k, or the lag's force), that force, the device strokes ``D^T u`` and their rates
``D^T u'``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol

import numpy as np

from .buildings import Building
from .criteria import BuildingResponse
from .ground_motion import GroundMotion, resample
from .structure import discretise_state_space

__all__ = [
    "Controller",
    "Sensors",
    "ClosedLoopHistory",
    "ControlStepModel",
    "control_step_model",
    "ground_windows",
    "measurement_matrices",
    "measurement_noise_rms",
    "n_sensors",
    "run_closed_loop",
    "simulate_building",
    "substeps_for",
]


class Controller(Protocol):
    """A feedback law the simulator calls once per control step.

    ``reset()`` is called once before the first step. ``command(y)`` gets the measurement
    ``y_k`` (see the module docstring for exactly which sample) and returns the commanded device
    forces [N], shape (n_devices,); the simulator clips them to the caps.
    """

    def reset(self) -> None: ...

    def command(self, y: np.ndarray) -> np.ndarray: ...


# --------------------------------------------------------------------------------------
# Sensors
# --------------------------------------------------------------------------------------


def _indices(label: str, value) -> tuple[int, ...]:
    values = tuple(value)
    for item in values:
        if isinstance(item, bool) or not isinstance(item, (int, np.integer)) or item < 0:
            raise ValueError(f"{label}: need non-negative 0-based integer indices, got {values!r}")
    if len(set(values)) != len(values):
        raise ValueError(f"{label}: indices must not repeat, got {values!r}")
    return tuple(int(item) for item in values)


def _noise(label: str, value) -> float:
    try:
        rms = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{label}: must be a number, got {value!r}") from None
    if not (math.isfinite(rms) and rms >= 0):
        raise ValueError(f"{label}: must be finite and >= 0, got {value!r}")
    return rms


@dataclasses.dataclass(frozen=True)
class Sensors:
    """Which responses the controller measures, in this order.

    Attributes:
        acceleration_floors: 0-based floors (0 = first floor above the ground) with an absolute
            accelerometer [m/s^2].
        drift_stories: 0-based stories (story 0 joins the ground to floor 0) with a drift sensor
            u_i - u_{i-1} [m].
        ground: whether the ground acceleration [m/s^2] is measured (last).
        state: whether the full state x = [u, u'] is measured exactly (first): displacements [m]
            then velocities [m/s]; see :meth:`full_state`.
        acceleration_noise_rms: RMS of the white measurement noise on each accelerometer [m/s^2].
        drift_noise_rms: RMS of the noise on each drift sensor [m].
        ground_noise_rms: RMS of the noise on the ground accelerometer [m/s^2].

    The noise is Gaussian, independent between sensors and steps, drawn from its own generator
    (``noise_seed`` of :func:`run_closed_loop`). The state measurement is noise-free.
    """

    acceleration_floors: tuple[int, ...] = ()
    drift_stories: tuple[int, ...] = ()
    ground: bool = False
    state: bool = False
    acceleration_noise_rms: float = 0.0
    drift_noise_rms: float = 0.0
    ground_noise_rms: float = 0.0

    def __post_init__(self):
        object.__setattr__(
            self, "acceleration_floors", _indices("sensors.acceleration_floors", self.acceleration_floors)
        )
        object.__setattr__(self, "drift_stories", _indices("sensors.drift_stories", self.drift_stories))
        for field in ("ground", "state"):
            value = getattr(self, field)
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"sensors.{field}: must be True or False, got {value!r}")
            object.__setattr__(self, field, bool(value))
        for field in ("acceleration_noise_rms", "drift_noise_rms", "ground_noise_rms"):
            object.__setattr__(self, field, _noise(f"sensors.{field}", getattr(self, field)))
        if not (self.state or self.acceleration_floors or self.drift_stories or self.ground):
            raise ValueError(f"sensors: measure at least one quantity, got {self!r}")

    @classmethod
    def full_state(cls) -> Sensors:
        """The full state x = [u, u'] measured exactly (the state-feedback case)."""
        return cls(state=True)

    @property
    def is_full_state(self) -> bool:
        """Only the exact state, nothing else."""
        return self.state and not (self.acceleration_floors or self.drift_stories or self.ground)


def _check_against(building: Building, sensors: Sensors) -> None:
    n = building.n_floors
    for field in ("acceleration_floors", "drift_stories"):
        indices = getattr(sensors, field)
        outside = [i for i in indices if i >= n]
        if outside:
            raise ValueError(
                f"sensors.{field}: index {outside[0]} is outside the building's {n} "
                f"(0-based 0..{n - 1}), got {indices!r}"
            )


def measurement_matrices(building: Building, sensors: Sensors) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C_y, D_y, F_y) with ``y = C_y x + D_y f + F_y ag`` for x = [u, u'] (2n,), device forces f
    [N] and ground acceleration ag [m/s^2]; shapes (n_y, 2n), (n_y, n_devices), (n_y,).

    Rows, in order: the state (if measured), the absolute accelerations of
    ``acceleration_floors``, the drifts of ``drift_stories``, the ground acceleration. The
    absolute acceleration u'' + r ag = M^-1 (-K u - C u' + D f) does not depend on ag.
    """
    _check_against(building, sensors)
    n, n_dev = building.n_floors, building.n_devices
    a, b, _ = building.state_space()
    drift = np.hstack([building.interstory_drift_matrix(), np.zeros((n, n))])
    c_rows, d_rows, f_rows = [], [], []
    if sensors.state:
        c_rows.append(np.eye(2 * n))
        d_rows.append(np.zeros((2 * n, n_dev)))
        f_rows.append(np.zeros(2 * n))
    floors = list(sensors.acceleration_floors)
    c_rows.append(a[n:][floors])
    d_rows.append(b[n:][floors])
    f_rows.append(np.zeros(len(floors)))
    stories = list(sensors.drift_stories)
    c_rows.append(drift[stories])
    d_rows.append(np.zeros((len(stories), n_dev)))
    f_rows.append(np.zeros(len(stories)))
    if sensors.ground:
        c_rows.append(np.zeros((1, 2 * n)))
        d_rows.append(np.zeros((1, n_dev)))
        f_rows.append(np.ones(1))
    return np.vstack(c_rows), np.vstack(d_rows), np.concatenate(f_rows)


def measurement_noise_rms(building: Building, sensors: Sensors) -> np.ndarray:
    """The noise RMS of each measurement row (units of the row), in :func:`measurement_matrices` order."""
    _check_against(building, sensors)
    parts = []
    if sensors.state:
        parts.append(np.zeros(2 * building.n_floors))
    parts.append(np.full(len(sensors.acceleration_floors), sensors.acceleration_noise_rms))
    parts.append(np.full(len(sensors.drift_stories), sensors.drift_noise_rms))
    if sensors.ground:
        parts.append(np.full(1, sensors.ground_noise_rms))
    return np.concatenate(parts)


def n_sensors(building: Building, sensors: Sensors) -> int:
    """Number of sensors for J16: one per measurement row (the full state counts 2n)."""
    return int(measurement_matrices(building, sensors)[0].shape[0])


# --------------------------------------------------------------------------------------
# One control step, exactly
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ControlStepModel:
    """``x[k+1] = phi x[k] + gamma_f f[k] + gamma_g @ window[k]`` over one control step.

    ``x`` is [u, u'] (2n,), followed by the n_devices actuator forces [N] with a lag. ``f[k]``
    (n_devices,) is the force held over the step [N] (with a lag: the actuator's target).
    ``window[k]`` (substeps + 1,) holds the ground acceleration [m/s^2] at the step's record
    samples, linear between them.
    """

    control_dt: float
    substeps: int
    phi: np.ndarray
    gamma_f: np.ndarray
    gamma_g: np.ndarray
    lag: bool


def _lag_times(building: Building, actuator_lag_s) -> np.ndarray:
    taus = np.broadcast_to(np.asarray(actuator_lag_s, dtype=np.float64), (building.n_devices,))
    if not np.all(np.isfinite(taus) & (taus > 0)):
        raise ValueError(
            f"actuator_lag_s: need one positive time constant [s] or one per device "
            f"({building.n_devices}), got {actuator_lag_s!r}"
        )
    return taus


def control_step_model(
    building: Building, control_dt: float, substeps: int = 1, actuator_lag_s=None
) -> ControlStepModel:
    """The exact model of one control step of ``control_dt`` [s] made of ``substeps`` record steps.

    ``actuator_lag_s`` (None, one time constant [s] or one per device) appends the first-order
    actuators f' = (f_cmd - f) / tau to the state, so x = [u, u', f].
    """
    if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps: must be a positive integer, got {substeps!r}")
    substeps = int(substeps)
    a, b, e = building.state_space()
    if actuator_lag_s is not None:
        taus = _lag_times(building, actuator_lag_s)
        n2, n_dev = b.shape
        a_lag = np.zeros((n2 + n_dev, n2 + n_dev))
        a_lag[:n2, :n2] = a
        a_lag[:n2, n2:] = b
        a_lag[n2:, n2:] = -np.diag(1.0 / taus)
        b = np.vstack([np.zeros((n2, n_dev)), np.diag(1.0 / taus)])
        e = np.concatenate([e, np.zeros(n_dev)])
        a = a_lag
    sub = discretise_state_space(a, b, e, float(control_dt) / substeps, "linear")
    n_x = a.shape[0]
    phi = np.eye(n_x)
    gamma_f = np.zeros_like(sub.gamma_f)
    gamma_g = np.zeros((n_x, substeps + 1))
    # Substep i's inputs reach the end of the step through the substeps after it.
    for i in reversed(range(substeps)):
        gamma_f += phi @ sub.gamma_f
        gamma_g[:, i] += phi @ sub.gamma_g0
        gamma_g[:, i + 1] += phi @ sub.gamma_g1
        phi = phi @ sub.phi
    return ControlStepModel(float(control_dt), substeps, phi, gamma_f, gamma_g, actuator_lag_s is not None)


def substeps_for(record_dt: float, control_dt: float) -> int:
    """Record samples per control step: control_dt / record_dt rounded when it is a whole number
    (to 1e-9), else rounded up; at least 1 (a coarser record is resampled to the control step)."""
    ratio = float(control_dt) / float(record_dt)
    substeps = max(1, int(round(ratio)))
    if abs(ratio - substeps) > 1e-9 * ratio and ratio > 1:
        substeps = int(math.ceil(ratio))
    return substeps


def ground_windows(motion: GroundMotion, control_dt: float, substeps: int) -> np.ndarray:
    """(T - 1, substeps + 1) ground samples [m/s^2] of each control step, for the T control samples
    t_k = k control_dt within the record; ``substeps`` from :func:`substeps_for`."""
    fine_dt = control_dt / substeps
    if abs(motion.dt - fine_dt) > 1e-12 * fine_dt:
        motion = resample(motion, fine_dt)
    ground = motion.acceleration
    n_steps = (ground.size - 1) // substeps
    if n_steps < 1:
        raise ValueError(
            f"motion: {motion.name!r} lasts {motion.duration!r} s, shorter than one control step "
            f"of {control_dt!r} s"
        )
    index = np.arange(n_steps)[:, None] * substeps + np.arange(substeps + 1)[None, :]
    return ground[index]


# --------------------------------------------------------------------------------------
# Closed loop
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class ClosedLoopHistory:
    """Everything one closed-loop run produced, at the control samples t_k = k control_dt.

    response: the :class:`~.criteria.BuildingResponse`. ground: (T,) ground acceleration
    [m/s^2] at t_k. command: (T, n_devices) the clipped command issued at step k [N] (it acts
    over step k + delay_steps). measurement: (T, n_y) what the controller got at step k (empty
    columns without a controller). state: (T, n_x) x_k = [u, u'] (and the actuator forces with
    a lag).
    """

    response: BuildingResponse
    ground: np.ndarray
    command: np.ndarray
    measurement: np.ndarray
    state: np.ndarray


def _delay_steps(value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"delay_steps: must be an integer >= 0, got {value!r}")
    return int(value)


def _checked_command(raw, n_devices: int, step: int) -> np.ndarray:
    command = np.asarray(raw, dtype=np.float64)
    if command.shape != (n_devices,):
        raise ValueError(
            f"controller.command: step {step} returned shape {command.shape}, expected ({n_devices},)"
        )
    if not np.all(np.isfinite(command)):
        raise ValueError(f"controller.command: step {step} returned a non-finite force {command.tolist()}")
    return command


def run_closed_loop(
    building: Building,
    motion: GroundMotion,
    controller: Controller | None = None,
    control_dt: float = 0.01,
    delay_steps: int = 0,
    actuator_lag_s=None,
    sensors: Sensors | None = None,
    noise_seed: int | np.random.Generator = 0,
) -> ClosedLoopHistory:
    """Simulate ``building`` from rest under ``motion`` with ``controller`` in the loop.

    See the module docstring for the timing. ``controller=None`` is the uncontrolled building
    (zero forces; no measurements are formed). ``sensors`` defaults to the full state.
    ``noise_seed`` seeds (or is) the generator of the measurement noise.
    """
    control_dt = float(control_dt)
    if not (math.isfinite(control_dt) and control_dt > 0):
        raise ValueError(f"control_dt: must be positive and finite [s], got {control_dt!r}")
    delay = _delay_steps(delay_steps)
    sensors = Sensors.full_state() if sensors is None else sensors
    substeps = substeps_for(motion.dt, control_dt)
    windows = ground_windows(motion, control_dt, substeps)
    model = control_step_model(building, control_dt, substeps, actuator_lag_s)
    n, n_dev = building.n_floors, building.n_devices
    n_samples = windows.shape[0] + 1
    ground = np.append(windows[:, 0], windows[-1, -1])
    caps = building.force_caps

    if controller is not None:
        c_y, d_y, f_y = measurement_matrices(building, sensors)
        noise_rms = measurement_noise_rms(building, sensors)
        rng = noise_seed if isinstance(noise_seed, np.random.Generator) else np.random.default_rng(noise_seed)
        noisy = bool(np.any(noise_rms > 0))
        controller.reset()
        measurements = np.zeros((n_samples, c_y.shape[0]))
    else:
        measurements = np.zeros((n_samples, 0))

    states = np.zeros((n_samples, model.phi.shape[0]))
    commands = np.zeros((n_samples, n_dev))
    held = np.zeros((n_samples, n_dev))  # the force held over step k (the lag's target with a lag)
    in_flight = [np.zeros(n_dev) for _ in range(delay)]
    phi_t, gamma_f_t, gamma_g_t = model.phi.T, model.gamma_f.T, model.gamma_g.T
    x = states[0].copy()
    previous = np.zeros(n_dev)
    for k in range(n_samples):
        states[k] = x
        if controller is not None:
            force_before = x[2 * n :] if model.lag else previous
            y = c_y @ x[: 2 * n] + d_y @ force_before + f_y * ground[k]
            if noisy:
                y = y + noise_rms * rng.standard_normal(noise_rms.size)
            measurements[k] = y
            commands[k] = np.clip(_checked_command(controller.command(y), n_dev, k), -caps, caps)
        if delay:
            in_flight.append(commands[k])
            held[k] = in_flight.pop(0)
        else:
            held[k] = commands[k]
        previous = held[k]
        if k + 1 < n_samples:
            x = x @ phi_t + held[k] @ gamma_f_t + windows[k] @ gamma_g_t

    displacement, velocity = states[:, :n], states[:, n : 2 * n]
    acting = states[:, 2 * n :] if model.lag else held
    a, b, _ = building.state_space()
    absolute_acceleration = states[:, : 2 * n] @ a[n:].T + acting @ b[n:].T
    response = BuildingResponse(
        displacement=displacement,
        velocity=velocity,
        absolute_acceleration=absolute_acceleration,
        device_force=acting,
        device_stroke=displacement @ building.devices,
        device_velocity=velocity @ building.devices,
        dt=control_dt,
    )
    return ClosedLoopHistory(response, ground, commands, measurements, states)


def simulate_building(
    building: Building,
    motion: GroundMotion,
    controller: Controller | None = None,
    control_dt: float = 0.01,
    delay_steps: int = 0,
    actuator_lag_s=None,
    sensors: Sensors | None = None,
    noise_seed: int | np.random.Generator = 0,
) -> BuildingResponse:
    """The :class:`~.criteria.BuildingResponse` of :func:`run_closed_loop` (same arguments)."""
    return run_closed_loop(
        building, motion, controller, control_dt, delay_steps, actuator_lag_s, sensors, noise_seed
    ).response
