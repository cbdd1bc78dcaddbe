"""The exact discretisation of a :class:`~jaxrl_delay.physics.plant.Plant` and its simulations
(NumPy, float64).

Units are SI: displacement [m] (relative to the ground), velocity [m/s], acceleration [m/s^2],
force [N], time [s].

Discretisation (:func:`discretise`). The continuous model x' = A x + B f + E ag (x = [u, u'],
:meth:`~jaxrl_delay.physics.plant.Plant.state_space`) becomes an exact map over one step of
length ``dt`` from the matrix exponential, so it is stable for any step: the device forces are
held over the step (zero-order hold) and the ground acceleration is linear between record
samples (first-order hold, the default) or held. A control step may span ``substeps`` record
samples; the map then weighs each of the ``substeps + 1`` ground samples inside the step::

    x[k+1] = phi x[k] + gamma_f f[k] + gamma_g @ window[k]

With ``actuator_lag_s = tau`` the devices are first-order actuators, f' = (f_cmd - f) / tau,
whose forces join the state (x = [u, u', f]) and f[k] is their command.

Simulations. :func:`simulate` runs a plant open-loop at the record's own samples (forces given
per sample). :func:`run_closed_loop` runs it with a :class:`Controller` in the loop at a control
step: at control step k (t_k = k control_dt) the controller gets the measurement
``y_k = C_y x_k + D_y f(t_k^-) + F_y ag_k + noise_k`` (:mod:`jaxrl_delay.physics.sensors`; f(t_k^-)
is the force held over step k-1, zero at k = 0, or the lag's force) and returns a command, clipped
to each device's cap, that takes effect ``delay_steps`` steps later (the commands before the first
are zero). When the record's sample interval is finer than the control step, each control step
spans ``S`` record samples; otherwise (``S = 1``) the record is resampled linearly to the
control step; a record step that does not divide the control step is resampled (linearly) to
``control_dt / S``. The recorded :class:`~jaxrl_delay.physics.criteria.Response` holds, at t_k,
floor displacements and velocities, the absolute floor accelerations with the force acting just
after t_k (the one held over step k, or the lag's force), that force, the device strokes
``D^T u`` and their rates ``D^T u'``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol

import numpy as np
import scipy.linalg

from .criteria import Response
from .ground_motion import GroundMotion, resample
from .plant import Plant
from .sensors import Sensors, measurement_matrices, measurement_noise_rms

__all__ = [
    "ClosedLoopHistory",
    "Controller",
    "StepModel",
    "check_delay_steps",
    "discretise",
    "discretise_state_space",
    "ground_windows",
    "recurse",
    "run_closed_loop",
    "simulate",
    "simulate_building",
    "substeps_for",
]


# --------------------------------------------------------------------------------------
# One step, exactly
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class StepModel:
    """``x[k+1] = phi x[k] + gamma_f f[k] + gamma_g @ window[k]`` over one step of ``dt`` [s].

    ``x`` (n_x,) is [u, u'] (2n,), followed by the n_devices actuator forces [N] with a lag
    (``lag``). ``f[k]`` (n_devices,) is the force held over the step [N] (with a lag: the
    actuators' command). ``window[k]`` (substeps + 1,) holds the ground acceleration [m/s^2] at
    the step's record samples, linear between them (``interpolation="linear"``) or held
    (``"hold"``). Shapes: phi (n_x, n_x), gamma_f (n_x, n_devices), gamma_g (n_x, substeps + 1).
    """

    dt: float
    substeps: int
    phi: np.ndarray
    gamma_f: np.ndarray
    gamma_g: np.ndarray
    interpolation: str = "linear"
    lag: bool = False

    @property
    def gamma_g0(self) -> np.ndarray:
        """The weight of the step's first ground sample (one substep only)."""
        return self._ground(0)

    @property
    def gamma_g1(self) -> np.ndarray:
        """The weight of the step's last ground sample (one substep only; zero when held)."""
        return self._ground(1)

    @property
    def gamma_w(self) -> np.ndarray:
        """``gamma_g0 + phi gamma_g1``: the ground's input to the shifted state ``x - gamma_g1 ag``, for
        which the ground samples are a white input (the first-order-hold form of
        ``scipy.signal.cont2discrete``; one substep only)."""
        return self.gamma_g0 + self.phi @ self.gamma_g1

    def _ground(self, column: int) -> np.ndarray:
        if self.substeps != 1:
            raise ValueError(f"StepModel: gamma_g0/gamma_g1 need one substep, got {self.substeps}; use gamma_g")
        return self.gamma_g[:, column]


def _exact_step(a, b, e, dt: float, interpolation: str):
    """(phi, gamma_f, gamma_g0, gamma_g1) of ``x' = a x + b f + e ag`` over ``dt`` [s].

    The augmented-matrix exponential gives, in one call, the state transition Phi = e^{A dt},
    the zero-order-hold input matrix G0 = int_0^dt e^{A s} ds B and the first-order-hold
    correction G1 = int_0^dt e^{A s} (dt - s)/dt ds B. For an input that is linear over the
    step, x[k+1] = Phi x[k] + (G0 - G1) w[k] + G1 w[k+1]; for a held input, G0 w[k].
    """
    dt = float(dt)
    if not math.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt: must be positive and finite, got {dt!r}")
    if interpolation not in ("linear", "hold"):
        raise ValueError(f"interpolation: must be 'linear' or 'hold', got {interpolation!r}")
    a, b, e = (np.asarray(v, dtype=np.float64) for v in (a, b, e))
    n = a.shape[0]
    if a.shape != (n, n):
        raise ValueError(f"a: expected a square matrix, got shape {a.shape}")
    if b.ndim != 2 or b.shape[0] != n:
        raise ValueError(f"b: expected shape ({n}, n_inputs), got {b.shape}")
    if e.shape != (n,):
        raise ValueError(f"e: expected shape ({n},), got {e.shape}")
    for label, value in (("a", a), ("b", b), ("e", e)):
        if not np.all(np.isfinite(value)):
            raise ValueError(f"{label}: must be finite, got {value.tolist()}")
    # The ground column goes last, after the held inputs.
    inputs = np.concatenate([b, e[:, None]], axis=1)
    m = inputs.shape[1]
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n] = a * dt
    big[:n, n : n + m] = inputs * dt
    big[n : n + m, n + m :] = np.eye(m)
    exp_big = scipy.linalg.expm(big)
    phi = exp_big[:n, :n]
    g0 = exp_big[:n, n : n + m]
    g1 = exp_big[:n, n + m :]
    ground = m - 1
    if interpolation == "linear":
        return phi, g0[:, :ground], g0[:, ground] - g1[:, ground], g1[:, ground]
    return phi, g0[:, :ground], g0[:, ground], np.zeros(n)


def discretise_state_space(a, b, e, dt: float, interpolation: str = "linear") -> StepModel:
    """Discretise ``x' = a x + b f + e ag`` exactly over steps of ``dt`` seconds (one substep).

    ``a`` (n_x, n_x), ``b`` (n_x, n_inputs) for the held inputs f (e.g. device forces [N]),
    ``e`` (n_x,) for the ground acceleration ag [m/s^2].
    """
    phi, gamma_f, g0, g1 = _exact_step(a, b, e, dt, interpolation)
    return StepModel(float(dt), 1, phi, gamma_f, np.stack([g0, g1], axis=1), interpolation)


def _lag_times(plant: Plant, actuator_lag_s) -> np.ndarray:
    taus = np.broadcast_to(np.asarray(actuator_lag_s, dtype=np.float64), (plant.n_devices,))
    if not np.all(np.isfinite(taus) & (taus > 0)):
        raise ValueError(
            f"actuator_lag_s: need one positive time constant [s] or one per device "
            f"({plant.n_devices}), got {actuator_lag_s!r}"
        )
    return taus


def discretise(plant: Plant, dt: float, substeps: int = 1, interpolation: str = "linear",
               actuator_lag_s=None) -> StepModel:
    """The exact model of one step of ``dt`` [s] made of ``substeps`` record steps.

    ``actuator_lag_s`` (None, one time constant [s] or one per device) appends the first-order
    actuators f' = (f_cmd - f) / tau to the state, so x = [u, u', f].
    """
    if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps: must be a positive integer, got {substeps!r}")
    substeps = int(substeps)
    a, b, e = plant.state_space()
    if actuator_lag_s is not None:
        taus = _lag_times(plant, actuator_lag_s)
        n2, n_dev = b.shape
        a_lag = np.zeros((n2 + n_dev, n2 + n_dev))
        a_lag[:n2, :n2] = a
        a_lag[:n2, n2:] = b
        a_lag[n2:, n2:] = -np.diag(1.0 / taus)
        b = np.vstack([np.zeros((n2, n_dev)), np.diag(1.0 / taus)])
        e = np.concatenate([e, np.zeros(n_dev)])
        a = a_lag
    sub_phi, sub_f, sub_g0, sub_g1 = _exact_step(a, b, e, float(dt) / substeps, interpolation)
    n_x = a.shape[0]
    phi = np.eye(n_x)
    gamma_f = np.zeros_like(sub_f)
    gamma_g = np.zeros((n_x, substeps + 1))
    # Substep i's inputs reach the end of the step through the substeps after it. The two loops
    # are the same sum in two rounding orders: one device's model is built forwards and a
    # multi-device model backwards, so each keeps the float64 bits its results were made with.
    if plant.n_devices == 1:
        for i in range(substeps):
            gamma_f = sub_phi @ gamma_f + sub_f
            gamma_g = sub_phi @ gamma_g
            gamma_g[:, i] += sub_g0
            gamma_g[:, i + 1] += sub_g1
            phi = sub_phi @ phi
    else:
        for i in reversed(range(substeps)):
            gamma_f += phi @ sub_f
            gamma_g[:, i] += phi @ sub_g0
            gamma_g[:, i + 1] += phi @ sub_g1
            phi = phi @ sub_phi
    return StepModel(float(dt), substeps, phi, gamma_f, gamma_g, interpolation, actuator_lag_s is not None)


def substeps_for(record_dt: float, control_dt: float) -> int:
    """Record samples per control step: control_dt / record_dt rounded when it is a whole number
    (to 1e-9), else rounded up; at least 1 (a coarser record is resampled to the control step)."""
    ratio = float(control_dt) / float(record_dt)
    substeps = max(1, int(round(ratio)))
    if abs(ratio - substeps) > 1e-9 * ratio and ratio > 1:
        substeps = int(math.ceil(ratio))
    return substeps


def ground_windows(motion: GroundMotion, control_dt: float, substeps: int,
                   episode_steps: int | None = None) -> np.ndarray:
    """(T, substeps + 1) ground samples [m/s^2] of each control step, resampled to
    ``control_dt / substeps`` when the record's step differs.

    ``episode_steps=None``: the T whole control steps within the record; an int: T =
    ``episode_steps`` steps, zero past the record's end.
    """
    fine_dt = control_dt / substeps
    if abs(motion.dt - fine_dt) > 1e-12 * fine_dt:
        motion = resample(motion, fine_dt)
    ground = motion.acceleration
    if episode_steps is None:
        episode_steps = (ground.size - 1) // substeps
        if episode_steps < 1:
            raise ValueError(
                f"motion: {motion.name!r} lasts {motion.duration!r} s, shorter than one control step "
                f"of {control_dt!r} s"
            )
    else:
        need = episode_steps * substeps + 1
        ground = np.zeros(need)
        k = min(need, motion.n_samples)
        ground[:k] = motion.acceleration[:k]
    index = np.arange(episode_steps)[:, None] * substeps + np.arange(substeps + 1)[None, :]
    return ground[index]


def recurse(phi, drive) -> np.ndarray:
    """x[0] = 0, x[k+1] = phi x[k] + drive[k]; returns x[0..len(drive)]."""
    x = np.zeros((drive.shape[0] + 1, phi.shape[0]))
    phi_t = phi.T
    for k in range(drive.shape[0]):
        x[k + 1] = x[k] @ phi_t + drive[k]
    return x


# --------------------------------------------------------------------------------------
# Open loop at the record's samples
# --------------------------------------------------------------------------------------


def simulate(plant: Plant, motion: GroundMotion, forces: np.ndarray | None = None,
             interpolation: str = "linear") -> Response:
    """Simulate ``plant`` from rest under ``motion`` at the record's samples.

    The ground acceleration is linear between record samples (``interpolation="linear"``) or
    held (``"hold"``); ``forces`` [N], one per record sample ((n,) for one device, else
    (n, n_devices)), is held over each sample interval (zero when omitted).
    """
    n, n_dev = motion.n_samples, plant.n_devices
    forces = np.zeros((n, n_dev)) if forces is None else np.asarray(forces, dtype=np.float64)
    if forces.shape == (n,) and n_dev == 1:
        forces = forces[:, None]
    if forces.shape != (n, n_dev):
        raise ValueError(f"forces: need one value per record sample and device, shape ({n}, {n_dev}), "
                         f"got {forces.shape}")
    if not np.all(np.isfinite(forces)):
        raise ValueError("forces: must be finite")
    model = discretise(plant, motion.dt, 1, interpolation)
    ground = np.asarray(motion.acceleration, dtype=np.float64)
    # The inhomogeneous term of each step is known up front; only the recursion is a loop.
    ground_next = np.append(ground[1:], 0.0)
    drive = forces @ model.gamma_f.T + np.outer(ground, model.gamma_g0) + np.outer(ground_next, model.gamma_g1)
    x = recurse(model.phi, drive[:-1])
    outputs = plant.output_matrices()

    def output(name):
        c_x, d_f, d_g = outputs[name]
        return x @ c_x.T + forces @ d_f.T + np.outer(ground, d_g)

    displacement, velocity = output("displacement"), output("velocity")
    return Response(
        displacement=displacement,
        velocity=velocity,
        absolute_acceleration=output("absolute_acceleration"),
        device_force=forces,
        device_stroke=displacement @ plant.devices,
        device_velocity=velocity @ plant.devices,
        dt=motion.dt,
        relative_acceleration=output("relative_acceleration"),
        ground_acceleration=ground,
    )


# --------------------------------------------------------------------------------------
# Closed loop at a control step
# --------------------------------------------------------------------------------------


class Controller(Protocol):
    """A feedback law the simulator calls once per control step.

    ``reset()`` is called once before the first step. ``command(y)`` gets the measurement
    ``y_k`` (see the module docstring for exactly which sample) and returns the commanded device
    forces [N], shape (n_devices,); the simulator clips them to the caps.
    """

    def reset(self) -> None: ...

    def command(self, y: np.ndarray) -> np.ndarray: ...


@dataclasses.dataclass(frozen=True, eq=False)
class ClosedLoopHistory:
    """Everything one closed-loop run produced, at the control samples t_k = k control_dt.

    response: the :class:`~jaxrl_delay.physics.criteria.Response`. ground: (T,) ground
    acceleration [m/s^2] at t_k. command: (T, n_devices) the clipped command issued at step k [N]
    (it acts over step k + delay_steps). measurement: (T, n_y) what the controller got at step k
    (empty columns without a controller). state: (T, n_x) x_k = [u, u'] (and the actuator forces
    with a lag).
    """

    response: Response
    ground: np.ndarray
    command: np.ndarray
    measurement: np.ndarray
    state: np.ndarray


def check_delay_steps(value) -> int:
    """``value`` as a whole number of control steps >= 0 (an integral float too); a clear error otherwise."""
    whole = isinstance(value, (int, np.integer, float)) and not isinstance(value, bool) and float(value).is_integer()
    if not whole or value < 0:
        raise ValueError(f"delay_steps: must be a whole number of control steps >= 0, got {value!r}")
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
    plant: Plant,
    motion: GroundMotion,
    controller: Controller | None = None,
    control_dt: float = 0.01,
    delay_steps: int = 0,
    actuator_lag_s=None,
    sensors: Sensors | None = None,
    noise_seed: int | np.random.Generator = 0,
) -> ClosedLoopHistory:
    """Simulate ``plant`` from rest under ``motion`` with ``controller`` in the loop.

    See the module docstring for the timing. ``controller=None`` is the uncontrolled plant
    (zero forces; no measurements are formed). ``sensors`` defaults to the full state.
    ``noise_seed`` seeds (or is) the generator of the measurement noise.
    """
    control_dt = float(control_dt)
    if not (math.isfinite(control_dt) and control_dt > 0):
        raise ValueError(f"control_dt: must be positive and finite [s], got {control_dt!r}")
    delay = check_delay_steps(delay_steps)
    sensors = Sensors.full_state() if sensors is None else sensors
    substeps = substeps_for(motion.dt, control_dt)
    windows = ground_windows(motion, control_dt, substeps)
    model = discretise(plant, control_dt, substeps, "linear", actuator_lag_s)
    n, n_dev = plant.n_floors, plant.n_devices
    n_samples = windows.shape[0] + 1
    ground = np.append(windows[:, 0], windows[-1, -1])
    caps = plant.force_caps

    if controller is not None:
        c_y, d_y, f_y = measurement_matrices(plant, sensors)
        noise_rms = measurement_noise_rms(plant, sensors)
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
    a, b, _ = plant.state_space()
    absolute_acceleration = states[:, : 2 * n] @ a[n:].T + acting @ b[n:].T
    response = Response(
        displacement=displacement,
        velocity=velocity,
        absolute_acceleration=absolute_acceleration,
        device_force=acting,
        device_stroke=displacement @ plant.devices,
        device_velocity=velocity @ plant.devices,
        dt=control_dt,
    )
    return ClosedLoopHistory(response, ground, commands, measurements, states)


def simulate_building(*args, **kwargs) -> Response:
    """The :class:`~jaxrl_delay.physics.criteria.Response` of :func:`run_closed_loop` (same arguments)."""
    return run_closed_loop(*args, **kwargs).response
