"""A multi-device building under delayed, optionally lagged actuation, as pure JAX functions.

gymnax-style, like :mod:`jaxrl_delay.envs.structural`: a :class:`BuildingEnv` holds only static
facts (shapes, which observation blocks exist); everything physical lives in a
:class:`BuildingEnvParams` pytree, so runs with different delays, ground motions, caps or reward
weights are one vmapped program.

Plant (SI units): a :class:`~jaxrl_delay.physics.buildings.Building`,
``M u'' + C u' + K u = -M r ag + D f`` with floor displacements u [m] relative to the ground,
ground acceleration ag [m/s^2] and device forces f [N] (n_devices of them), in the state
x = [u, u'] (2n,). With ``actuator_lag_s = tau`` [s] each device is a first-order actuator,
``f' = (f_cmd - f) / tau``, whose force is appended to the state: x = [u, u', f].

One environment step is one control step of ``control_dt`` seconds:

1. the action a in [-1, 1]^n_devices commands ``f_cmd = clip(a, -1, 1) * caps`` [N];
2. the command enters the delay line (:mod:`jaxrl_delay.envs.delay`); the command that acts over
   this step is the one issued ``delay`` steps ago (zero before any has arrived);
3. the building advances exactly (matrix exponential of the continuous system, the lag's states
   included) with that command held over the step and the ground acceleration linear between
   the record samples inside the step;
4. the sensors are read and the reward computed at the end of the step. Without a lag the force
   in the readings is the one that acted during the step (its left limit, as in
   :mod:`~jaxrl_delay.envs.structural`); with a lag the force is a state and continuous.

Observation (in this order): the sensors, each divided by its peak in the uncontrolled response
to the run's ground motion (so they are O(1)), then, with ``observe_pending``, the commands in
flight (d_max_steps x n_devices, soonest first, each over its device's cap, zero beyond the
delay), then, with ``observe_predicted``, the predicted state (below). The sensors are either the absolute accelerations [m/s^2] of ``accelerometer_floors``
and the drifts [m] of ``drift_stories`` or, with ``full_state``, the state x (u [m], u' [m/s], and
with a lag the actuator forces over their caps); ``observe_ground`` appends the ground
acceleration [m/s^2]. ``noise_rms`` adds white Gaussian noise of that RMS to each normalised
sensor reading, i.e. noise relative to the sensor's uncontrolled peak, drawn from the step's key.

Predicted state (``observe_predicted``): the estimate of x = [u, u'] (2n,) carried ``delay`` steps
ahead through the commands in flight with zero ground motion ahead: ``phi^d x_hat +
sum_j phi^(d-1-j) gamma_f c_j``, where the command just issued acts, each entry over its
uncontrolled peak. x_hat is the Kalman estimate of the LQG sample controller's filter on the env's
own readings (noise included; the same filter a residual's base law runs, see below), updated with
this step's readings, so the learner sees the state the LQG's feedback acts on (that feedback is
the delay-free gain on this prediction). Its model is the lag-free design model of
:mod:`jaxrl_delay.baselines.lqg`. With zero delay it is the estimate itself.

Reward of a step::

    w_drift (1 - max_i |d_i / h_i| / q_drift) + w_acc (1 - max_j |a_j| / q_acc)
        - force_penalty * sum_k |f_k| / cap_k

with d_i the story drifts, h_i the story heights, a_j the absolute floor accelerations (every
story and floor, not only the sensed ones), q_drift and q_acc the peaks of those two maxima over
the uncontrolled response (so each term is 1 uncontrolled at its peak instant, near 1 when calm),
and f the force acting on the building (the applied one). Episodes end only by the time limit.

Residual (``residual=True``): the action corrects a base law, an LQG controller running on the
env's own sensor readings (noise included): each step it updates a Kalman filter's estimate from
the readings, then commands ``clip(-G [x_hat, commands in flight], -caps, caps)``; the env commands
``clip(s clip(a, -1, 1) caps + base, -caps, caps)``, s the correction's reach (``correction_scale``,
a fraction of each cap: 1 lets a correction span the whole force, a smaller one keeps it near the law). Its matrices are :class:`BaseLaw`, exported from
:class:`jaxrl_delay.baselines.lqg.LQGController` (:func:`base_law_from_lqg`), so a zero action
is that controller, step for step.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from ..physics.building_response import Sensors, control_step_model, measurement_matrices, substeps_for
from ..physics.buildings import Building
from ..physics.ground_motion import GroundMotion
from ..physics.simulation import recurse
from . import delay as delay_line
from .contract import is_whole
from .structural import ground_windows


@dataclasses.dataclass(frozen=True)
class BuildingEnvConfig:
    """Host-side settings of the building env (see the module docstring for what they mean).

    control_dt [s]: the control interval. episode_steps: control steps per episode (the record is
    zero-padded, free vibration, or trimmed). d_max_steps: the longest delay the program holds
    (static). actuator_lag_s: None (forces follow their commands at once) or the first-order lag's
    time constant tau [s]. accelerometer_floors: 0-based floors with absolute accelerometers
    (None: every floor). drift_stories: 0-based stories with drift sensors (story 0 joins the
    ground to floor 0). observe_ground: append the ground acceleration. full_state: observe the
    state x instead of the accelerometers and drift sensors (then leave those two unset).
    noise_rms [-]: measurement noise relative to each sensor's uncontrolled peak (0: none).
    reward_weights: (w_drift, w_acc) of the normalised peak drift ratio and peak absolute
    acceleration terms. force_penalty: reward lost per unit of sum_k |f_k| / cap_k.
    observe_pending: append the commands in flight. observe_predicted: append the predicted state
    (the estimator's arrays are then given to :func:`make_building_params`). residual: the action
    corrects the base law;
    correction_scale (0, 1]: the correction's reach as a fraction of each device's cap (residual only).
    """

    control_dt: float = 0.01
    episode_steps: int = 2000
    d_max_steps: int = 100
    actuator_lag_s: float | None = None
    accelerometer_floors: tuple[int, ...] | None = None
    drift_stories: tuple[int, ...] = ()
    observe_ground: bool = True
    full_state: bool = False
    noise_rms: float = 0.0
    reward_weights: tuple[float, float] = (1.0, 1.0)
    force_penalty: float = 0.0
    observe_pending: bool = False
    observe_predicted: bool = False
    residual: bool = False
    correction_scale: float = 1.0

    def __post_init__(self):
        def bad(field, value, why):
            raise ValueError(f"env.{field}: {why}, got {value!r}")

        def finite_number(value) -> bool:
            return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) \
                and math.isfinite(float(value))

        if not (finite_number(self.control_dt) and self.control_dt > 0):
            bad("control_dt", self.control_dt, "must be a positive number of seconds")
        for field, least in (("episode_steps", 1), ("d_max_steps", 0)):
            value = getattr(self, field)
            if not is_whole(value) or value < least:
                bad(field, value, f"must be a whole number >= {least}")
        if self.actuator_lag_s is not None and not (finite_number(self.actuator_lag_s) and self.actuator_lag_s > 0):
            bad("actuator_lag_s", self.actuator_lag_s, "must be None or a positive time constant [s]")
        if self.accelerometer_floors is not None:
            object.__setattr__(self, "accelerometer_floors",
                               _indices("accelerometer_floors", self.accelerometer_floors))
        object.__setattr__(self, "drift_stories", _indices("drift_stories", self.drift_stories))
        for field in ("observe_ground", "full_state", "observe_pending", "observe_predicted", "residual"):
            if not isinstance(getattr(self, field), (bool, np.bool_)):
                bad(field, getattr(self, field), "must be True or False")
            object.__setattr__(self, field, bool(getattr(self, field)))
        if self.full_state and (self.accelerometer_floors or self.drift_stories):
            raise ValueError(
                f"env.full_state: observes the state instead of the sensors, so leave "
                f"env.accelerometer_floors and env.drift_stories unset; got full_state=True with "
                f"accelerometer_floors={self.accelerometer_floors!r}, drift_stories={self.drift_stories!r}"
            )
        if not self.full_state and self.accelerometer_floors == () and not self.drift_stories \
                and not self.observe_ground:
            bad("accelerometer_floors", self.accelerometer_floors,
                "the observation would hold no sensor (no accelerometer, drift sensor, ground or state)")
        if not (finite_number(self.noise_rms) and self.noise_rms >= 0):
            bad("noise_rms", self.noise_rms, "must be a number >= 0 (relative to each sensor's peak)")
        weights = tuple(self.reward_weights) if isinstance(self.reward_weights, (tuple, list)) else None
        if weights is None or len(weights) != 2 or not all(finite_number(w) for w in weights):
            bad("reward_weights", self.reward_weights, "needs 2 finite weights (drift ratio, absolute acceleration)")
        object.__setattr__(self, "reward_weights", tuple(float(w) for w in weights))
        if not (finite_number(self.force_penalty) and self.force_penalty >= 0):
            bad("force_penalty", self.force_penalty, "must be a number >= 0 (it is a penalty)")
        if not (finite_number(self.correction_scale) and 0 < self.correction_scale <= 1):
            bad("correction_scale", self.correction_scale, "must be in (0, 1], a fraction of each device's cap")
        if self.correction_scale != 1 and not self.residual:
            bad("correction_scale", self.correction_scale,
                "scales a residual's correction: set agent.residual_on=lqg, or leave it at 1")

    def delay_steps(self, delay_s: float) -> int:
        """A delay [s] as whole control steps, refusing one that is not a whole number of steps,
        not shorter than the episode or longer than ``d_max_steps``."""
        delay_s = float(delay_s)
        if not math.isfinite(delay_s) or delay_s < 0:
            raise ValueError(f"delay: must be non-negative and finite, got {delay_s!r} s")
        steps = delay_s / self.control_dt
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise ValueError(f"delay: {delay_s!r} s is not a whole number of control steps of {self.control_dt} s")
        steps = int(round(steps))
        if steps >= self.episode_steps:
            raise ValueError(f"delay: {delay_s!r} s ({steps} steps) is not shorter than the episode "
                             f"({self.episode_steps} steps)")
        if steps > self.d_max_steps:
            raise ValueError(f"delay: {delay_s!r} s ({steps} steps) exceeds env.d_max_steps = {self.d_max_steps}")
        return steps


def _indices(field: str, value) -> tuple[int, ...]:
    try:
        values = tuple(value)
    except TypeError:
        raise ValueError(f"env.{field}: must be a list of 0-based indices, got {value!r}") from None
    if not all(is_whole(i) and i >= 0 for i in values):
        raise ValueError(f"env.{field}: must be non-negative whole 0-based indices, got {value!r}")
    values = tuple(int(i) for i in values)
    if len(set(values)) != len(values):
        raise ValueError(f"env.{field}: indices must not repeat, got {value!r}")
    return values


@struct.dataclass
class BuildingEnvParams:
    """Everything physical about one run, as arrays (a pytree; vmappable over runs).

    Over one control step ``x' = phi x + gamma_f f + gamma_g @ ground_windows[t]``, f the command
    acting over the step [N] (with a lag, the actuators' target) and ``ground_windows[t]`` the
    record samples [m/s^2] inside step t, both ends included. Readings are ``M_x x + M_f f``
    (plus ``sensor_g ag`` for the sensors); without a lag f is the held force, with a lag the
    force is in x and the ``_f`` matrices are zero and unused.
    """

    phi: jnp.ndarray  # (n_x, n_x)
    gamma_f: jnp.ndarray  # (n_x, n_devices) per N
    gamma_g: jnp.ndarray  # (n_x, S+1) per m/s^2
    ground_windows: jnp.ndarray  # (T, S+1) m/s^2
    acceleration_x: jnp.ndarray  # (n, n_x): absolute floor accelerations [m/s^2] from x
    acceleration_f: jnp.ndarray  # (n, n_devices) from the held force (per N)
    drift_u: jnp.ndarray  # (n, n): story drifts [m] from the floor displacements
    sensor_x: jnp.ndarray  # (n_sensors, n_x)
    sensor_f: jnp.ndarray  # (n_sensors, n_devices)
    sensor_g: jnp.ndarray  # (n_sensors,) per m/s^2 of ground acceleration
    sensor_scale: jnp.ndarray  # (n_sensors,) each sensor's uncontrolled peak, its unit
    force_caps: jnp.ndarray  # (n_devices,) N
    delay: jnp.ndarray  # int32, control steps
    story_heights: jnp.ndarray  # (n,) m
    peak_drift_ratio: jnp.ndarray  # uncontrolled peak over time of max_i |d_i / h_i| [-]
    peak_acceleration: jnp.ndarray  # uncontrolled peak over time of max_j |a_j| [m/s^2]
    reward_weights: jnp.ndarray  # (2,) drift ratio, absolute acceleration
    force_penalty: jnp.ndarray  # per unit of sum_k |f_k| / cap_k
    noise_rms: jnp.ndarray  # relative to sensor_scale
    correction_scale: jnp.ndarray  # a residual's correction reach, a fraction of each cap
    base: "BaseLaw"  # a residual env's base law, a predicting env's estimator (zeros otherwise)
    predict_phi: jnp.ndarray  # (2n, 2n) the design model's phi^delay (unused unless observe_predicted)
    predict_pending: jnp.ndarray  # (d_max * n_devices, 2n) commands in flight (soonest first) -> the prediction, per N
    state_scale: jnp.ndarray  # (2n,) the uncontrolled peaks of u [m] and u' [m/s], the prediction's unit


@struct.dataclass
class BaseLaw:
    """A residual env's LQG, as :class:`jaxrl_delay.baselines.lqg.LQGController` runs it (SI units).

    With the readings y [sensor units] and the innovation nu = y - c xs - d f_before: the shifted
    estimate xs + gain nu, the ground estimate disturbance_gain @ nu [m/s^2], the state estimate
    xs + gain nu + gamma_g1 ag [u in m, u' in m/s]; the command ``-feedback @ [estimate, commands in
    flight]`` [N] (the in-flight part zero-padded to d_max_steps x n_devices, soonest first); and the
    next prior ``phi xs' + gamma_f f_held + gamma_w ag``, f_held [N] the command acting over the step.
    """

    c: jnp.ndarray  # (n_sensors, 2n)
    d: jnp.ndarray  # (n_sensors, n_devices)
    gain: jnp.ndarray  # (2n, n_sensors)
    disturbance_gain: jnp.ndarray  # (n_sensors,)
    gamma_g1: jnp.ndarray  # (2n,)
    phi: jnp.ndarray  # (2n, 2n)
    gamma_f: jnp.ndarray  # (2n, n_devices)
    gamma_w: jnp.ndarray  # (2n,)
    feedback: jnp.ndarray  # (n_devices, 2n + d_max_steps * n_devices) N per unit of state / per N


@struct.dataclass
class BaseLawState:
    """The base law's memory: the readings at this state, its prior of the shifted state and the
    command that acted over the last step (zeros in a plain env)."""

    reading: jnp.ndarray  # (n_sensors,) in the sensors' units
    prior: jnp.ndarray  # (2n,)
    held: jnp.ndarray  # (n_devices,) N


@struct.dataclass
class BuildingEnvState:
    x: jnp.ndarray  # (n_x,) [u, u'] and, with a lag, the actuator forces [N]
    force_applied: jnp.ndarray  # (n_devices,) N acting on the building at the end of the last step
    line: delay_line.DelayLine  # commands [N], (d_max + 1, n_devices)
    t: jnp.ndarray  # int32 control step
    base: BaseLawState


@dataclasses.dataclass(frozen=True)
class BuildingEnv:
    """Static facts of the building env: shapes and which observation blocks exist (hashable)."""

    n_floors: int
    n_devices: int
    episode_steps: int
    d_max_steps: int
    n_sensors: int
    lagged: bool = False
    noisy: bool = False
    observe_pending: bool = False
    observe_predicted: bool = False  # append the predicted state (params.base's estimator)
    residual: bool = False  # the action corrects the base law (params.base)

    @property
    def estimates(self) -> bool:
        """Whether the env runs the base law's Kalman filter (a residual, or a predicted observation)."""
        return self.residual or self.observe_predicted

    @property
    def action_dim(self) -> int:
        """One action entry per device (a continuous env; :func:`jaxrl_delay.envs.contract.action_dim_of`)."""
        return self.n_devices

    @property
    def n_state(self) -> int:
        return 2 * self.n_floors + (self.n_devices if self.lagged else 0)

    @property
    def observation_size(self) -> int:
        return (self.n_sensors + (self.d_max_steps * self.n_devices if self.observe_pending else 0)
                + (2 * self.n_floors if self.observe_predicted else 0))

    @property
    def delay_free_size(self) -> int:
        """The leading observation entries that hold the sensors, before the commands in flight
        (:class:`jaxrl_delay.envs.contract.HasDelayFreeState`)."""
        return self.n_sensors

    def delay_of(self, params: BuildingEnvParams):
        """The run's delay [control steps] (traced)."""
        return params.delay

    def reset(self, key, params: BuildingEnvParams):
        dtype = params.phi.dtype
        state = BuildingEnvState(
            x=jnp.zeros((self.n_state,), dtype),
            force_applied=jnp.zeros((self.n_devices,), dtype),
            line=delay_line.full(self.d_max_steps, jnp.zeros((self.n_devices,), dtype)),
            t=jnp.zeros((), jnp.int32),
            base=BaseLawState(reading=jnp.zeros((self.n_sensors,), dtype),
                              prior=jnp.zeros((2 * self.n_floors,), dtype),
                              held=jnp.zeros((self.n_devices,), dtype)),
        )
        obs = self.observation(key, state, params)
        if self.estimates:
            state = state.replace(base=state.base.replace(reading=self._sensed(obs, params)))
        return obs, state

    def _sensed(self, obs, params: BuildingEnvParams):
        """The sensors' readings in their own units, noise included: what the base law measures."""
        return obs[:self.n_sensors] * params.sensor_scale

    def base_command(self, state: BuildingEnvState, params: BuildingEnvParams):
        """``(command [N], shifted estimate, ground estimate [m/s^2])`` of the base law at ``state``
        (one Kalman update from its readings, then the feedback on the estimate and the commands in
        flight, clipped to the caps)."""
        shifted, ground, estimate = _kalman_update(params.base, state.base, state.base.reading)
        in_flight = delay_line.pending(state.line, params.delay).reshape(-1)
        command = -jnp.dot(params.base.feedback, jnp.concatenate([estimate, in_flight]))
        return jnp.clip(command, -params.force_caps, params.force_caps), shifted, ground

    def predicted_state(self, reading, line, memory: BaseLawState, params: BuildingEnvParams):
        """The state [u [m], u' [m/s]] (2n,) predicted for the step at which a command issued now
        acts: the Kalman estimate from ``reading`` (the sensors in their units) carried through the
        commands in flight with zero ground ahead (module docstring)."""
        _, _, estimate = _kalman_update(params.base, memory, reading)
        in_flight = delay_line.pending(line, params.delay).reshape(-1)
        return jnp.dot(params.predict_phi, estimate) + jnp.dot(in_flight, params.predict_pending)

    def _ground_now(self, state: BuildingEnvState, params: BuildingEnvParams):
        # The sample at the start of step t; after the last step, the last window's far end.
        t = jnp.minimum(state.t, self.episode_steps - 1)
        row = params.ground_windows[t]
        return jnp.where(state.t < self.episode_steps, row[0], row[-1])

    def observation(self, key, state: BuildingEnvState, params: BuildingEnvParams):
        """The observation of ``state`` (what :meth:`step` returns with it), noise from ``key``."""
        return self._observe(key, state.x, state.force_applied, self._ground_now(state, params), state.line,
                             state.base, params)

    def _readings(self, matrix_x, matrix_f, x, force):
        out = _matvec(matrix_x, x)
        return out if self.lagged else out + _matvec(matrix_f, force)

    def _observe(self, key, x, force, ground, line, memory: BaseLawState, params: BuildingEnvParams):
        """``memory``: the estimator's prior for this state (used with ``observe_predicted`` only)."""
        sensors = (self._readings(params.sensor_x, params.sensor_f, x, force) + params.sensor_g * ground) \
            / params.sensor_scale
        if self.noisy:
            sensors = sensors + params.noise_rms * jax.random.normal(key, sensors.shape, sensors.dtype)
        parts = [sensors]
        if self.observe_pending:
            parts.append((delay_line.pending(line, params.delay) / params.force_caps).reshape(-1))  # soonest first
        if self.observe_predicted:
            reading = sensors * params.sensor_scale
            parts.append(self.predicted_state(reading, line, memory, params) / params.state_scale)
        return parts[0] if len(parts) == 1 else jnp.concatenate(parts)

    def commanded_force(self, action, params: BuildingEnvParams):
        """``clip(action, -1, 1) * caps`` [N] for an action of shape ``(n_devices,)``."""
        action = jnp.asarray(action)
        if action.shape != (self.action_dim,):
            raise ValueError(f"action: the building env takes a float array of shape ({self.action_dim},) in "
                             f"[-1, 1], one entry per device, got shape {action.shape} ({action.dtype})")
        return jnp.clip(action.astype(params.force_caps.dtype), -1.0, 1.0) * params.force_caps

    def step(self, key, state: BuildingEnvState, action, params: BuildingEnvParams):
        """Advance one control step. Returns (obs, state, reward, terminated, truncated, info)."""
        commanded = self.commanded_force(action, params)
        if self.residual:  # static: a plain env's program is unchanged
            base, shifted, ground_estimate = self.base_command(state, params)
            commanded = jnp.clip(params.correction_scale * commanded + base, -params.force_caps, params.force_caps)
        line = delay_line.push(state.line, commanded)
        arrived = delay_line.read(line, params.delay)
        window = params.ground_windows[jnp.minimum(state.t, self.episode_steps - 1)]
        x = _matvec(params.phi, state.x) + _matvec(params.gamma_f, arrived) + _matvec(params.gamma_g, window)
        n = self.n_floors
        applied = x[2 * n:] if self.lagged else arrived
        acceleration = self._readings(params.acceleration_x, params.acceleration_f, x, applied)
        drift = _matvec(params.drift_u, x[:n])
        worst_drift_ratio = jnp.max(jnp.abs(drift) / params.story_heights)
        worst_acceleration = jnp.max(jnp.abs(acceleration))
        closeness = 1.0 - jnp.stack([worst_drift_ratio / params.peak_drift_ratio,
                                     worst_acceleration / params.peak_acceleration])
        usage = jnp.sum(jnp.abs(applied) / params.force_caps)
        reward = jnp.sum(params.reward_weights * closeness) - params.force_penalty * usage
        memory = state.base
        if self.estimates:
            if not self.residual:  # the filter's update for this step, as base_command makes it
                shifted, ground_estimate, _ = _kalman_update(params.base, state.base, state.base.reading)
            law = params.base
            memory = memory.replace(prior=_matvec(law.phi, shifted) + _matvec(law.gamma_f, arrived)
                                    + law.gamma_w * ground_estimate, held=arrived)
        new_state = BuildingEnvState(x=x, force_applied=applied, line=line, t=state.t + 1, base=memory)
        info = {
            "displacement": x[:n],
            "velocity": x[n:2 * n],
            "absolute_acceleration": acceleration,
            "drift": drift,
            "force_applied": applied,
            "force_commanded": commanded,
            "ground_acceleration": window[-1],
        }
        obs = self._observe(key, x, applied, window[-1], line, memory, params)
        if self.estimates:
            new_state = new_state.replace(base=memory.replace(reading=self._sensed(obs, params)))
        truncated = new_state.t >= self.episode_steps
        return obs, new_state, reward, jnp.zeros((), bool), truncated, info

    def step_metrics(self, info, params: BuildingEnvParams) -> dict:
        """Per-step magnitudes whose episode maxima the trainer logs
        (:class:`jaxrl_delay.envs.contract.HasStepMetrics`): the worst story drift ratio [-], the
        worst absolute floor acceleration [m/s^2] and the largest device force [N]."""
        return {
            "drift_ratio": jnp.max(jnp.abs(info["drift"]) / params.story_heights),
            "absolute_acceleration": jnp.max(jnp.abs(info["absolute_acceleration"])),
            "force": jnp.max(jnp.abs(info["force_applied"])),
        }


def _kalman_update(law: BaseLaw, memory: BaseLawState, reading):
    """``(shifted estimate, ground estimate [m/s^2], state estimate)`` after one Kalman update of
    ``memory``'s prior with ``reading`` (the sensors in their units)."""
    innovation = reading - _matvec(law.c, memory.prior) - _matvec(law.d, memory.held)
    shifted = memory.prior + jnp.dot(law.gain, innovation)
    ground = jnp.dot(law.disturbance_gain, innovation)
    return shifted, ground, shifted + law.gamma_g1 * ground


_COLUMN_SUM_MAX = 8


def _matvec(a, x):
    """``a @ x`` over the last axis. For a short x, a sum of columns: XLA:CPU runs those tiny
    products as fused elementwise code, faster than a dot (see ``structural._matvec``); past a
    few columns the unrolled sum grows the program and a dot is as fast."""
    if x.shape[0] > _COLUMN_SUM_MAX:
        return jnp.dot(a, x)
    total = a[..., 0] * x[0]
    for j in range(1, x.shape[0]):
        total = total + a[..., j] * x[j]
    return total


# --------------------------------------------------------------------------------------
# Host side: the exact model, the sensors and the normalisers (float64)
# --------------------------------------------------------------------------------------


def acceleration_matrices(building: Building, lagged: bool):
    """``(A_x, A_f)`` with the absolute floor accelerations ``u'' + r ag = M^-1 (-K u - C u' + D f)
    = A_x x + A_f f`` [m/s^2]: the ground cancels. With a lag, f is in x and A_f is zero."""
    a, b, _ = building.state_space()
    n, n_dev = building.n_floors, building.n_devices
    acc_x, acc_f = a[n:], b[n:]
    if lagged:
        return np.hstack([acc_x, acc_f]), np.zeros((n, n_dev))
    return acc_x, acc_f


def sensor_matrices(building: Building, config: BuildingEnvConfig):
    """``(S_x, S_f, S_g)``: readings ``S_x x + S_f f + S_g ag`` in observation order, and the
    rows that are actuator forces (with ``full_state`` and a lag), whose scale is the cap.

    The readings are :func:`~jaxrl_delay.physics.building_response.measurement_matrices`'s (the
    LQG measures the same rows); with a lag the device forces are the last states, so their
    columns move from ``S_f`` into ``S_x`` and the full state also holds them."""
    check_against(building, config)
    n, n_dev = building.n_floors, building.n_devices
    floors = range(n) if config.accelerometer_floors is None else config.accelerometer_floors
    sensors = Sensors(acceleration_floors=() if config.full_state else tuple(floors),
                      drift_stories=() if config.full_state else tuple(config.drift_stories),
                      ground=config.observe_ground, state=config.full_state)
    s_x, s_f, s_g = measurement_matrices(building, sensors)
    force_rows = np.zeros(s_x.shape[0], bool)
    if config.actuator_lag_s is None:
        return s_x, s_f, s_g, force_rows
    s_x, s_f = np.hstack([s_x, s_f]), np.zeros_like(s_f)
    if config.full_state:  # the actuator forces follow [u, u'] in the state, and in the observation
        forces = np.hstack([np.zeros((n_dev, 2 * n)), np.eye(n_dev)])
        s_x = np.vstack([s_x[:2 * n], forces, s_x[2 * n:]])
        s_f = np.vstack([s_f[:2 * n], np.zeros((n_dev, n_dev)), s_f[2 * n:]])
        s_g = np.concatenate([s_g[:2 * n], np.zeros(n_dev), s_g[2 * n:]])
        force_rows = np.concatenate([force_rows[:2 * n], np.ones(n_dev, bool), force_rows[2 * n:]])
    return s_x, s_f, s_g, force_rows


def check_against(building: Building, config: BuildingEnvConfig) -> None:
    """Refuse sensor indices outside the building, naming the field and the value."""
    n = building.n_floors
    for field in ("accelerometer_floors", "drift_stories"):
        indices = getattr(config, field) or ()
        outside = [i for i in indices if i >= n]
        if outside:
            raise ValueError(f"env.{field}: index {outside[0]} is outside the {n}-story building "
                             f"(0-based 0..{n - 1}), got {indices!r}")


def uncontrolled_response(building: Building, phi, gamma_g, windows, lagged: bool):
    """At the control steps t_0 .. t_T, from rest and with no force: states (T+1, n_x),
    absolute accelerations (T+1, n), drifts (T+1, n) and ground accelerations (T+1,)."""
    x = recurse(phi, windows @ gamma_g.T)
    acc_x, _ = acceleration_matrices(building, lagged)
    n = building.n_floors
    drift = x[:, :n] @ building.interstory_drift_matrix().T
    ground = np.concatenate([windows[:, 0], windows[-1:, -1]])
    return x, x @ acc_x.T, drift, ground


def make_building_params(
    building: Building,
    motion: GroundMotion,
    config: BuildingEnvConfig,
    delay_s: float = 0.0,
    dtype=jnp.float32,
    base_law: dict | None = None,
) -> BuildingEnvParams:
    """Validated params of one run: the exact model of ``building`` under ``motion`` with the
    commands delayed by ``delay_s`` [s] (a whole number of control steps, shorter than the
    episode, at most ``d_max_steps``). The reward normalisers and the sensors' scales are the
    peaks of the uncontrolled response to ``motion``, computed here. ``base_law``: a residual
    env's base law, :func:`base_law_from_lqg`'s arrays (float64; required with
    ``config.residual`` or ``config.observe_predicted``, whose prediction runs its Kalman filter,
    and refused without them)."""
    check_against(building, config)
    delay = config.delay_steps(delay_s)
    lagged = config.actuator_lag_s is not None
    substeps = substeps_for(motion.dt, config.control_dt)
    model = control_step_model(building, config.control_dt, substeps, config.actuator_lag_s)
    phi, gamma_f, gamma_g = model.phi, model.gamma_f, model.gamma_g
    windows = ground_windows(motion, config.control_dt, substeps, int(config.episode_steps))
    x, acceleration, drift, ground = uncontrolled_response(building, phi, gamma_g, windows, lagged)
    heights = np.asarray(building.story_heights, np.float64)
    peak_drift_ratio = float(np.abs(drift / heights).max())
    peak_acceleration = float(np.abs(acceleration).max())
    if not (peak_drift_ratio > 0 and peak_acceleration > 0):
        raise ValueError(f"motion: {motion.name!r} gives no uncontrolled response within the episode "
                         f"(peak drift ratio {peak_drift_ratio}, peak acceleration {peak_acceleration} m/s^2), "
                         "so the reward has nothing to normalise by")
    sensor_x, sensor_f, sensor_g, force_rows = sensor_matrices(building, config)
    readings = x @ sensor_x.T + ground[:, None] * sensor_g
    peaks = np.abs(readings).max(axis=0)
    caps = np.asarray(building.force_caps, np.float64)
    # The actuator-force rows (full state with a lag, one per device in order) have no
    # uncontrolled response; their natural scale is the cap.
    peaks[force_rows] = caps[: int(force_rows.sum())]
    scale = np.where(peaks > 0, peaks, 1.0)
    acc_x, acc_f = acceleration_matrices(building, lagged)
    as_array = lambda v: jnp.asarray(v, dtype)  # noqa: E731
    law = _checked_base_law(base_law, building, config, sensor_x.shape[0])
    n_x = 2 * building.n_floors
    predict_phi, predict_pending = prediction_operators(law["phi"], law["gamma_f"], delay, int(config.d_max_steps))
    state_peaks = np.abs(x[:, :n_x]).max(axis=0)
    return BuildingEnvParams(
        phi=as_array(phi),
        gamma_f=as_array(gamma_f),
        gamma_g=as_array(gamma_g),
        ground_windows=as_array(windows),
        acceleration_x=as_array(acc_x),
        acceleration_f=as_array(acc_f),
        drift_u=as_array(building.interstory_drift_matrix()),
        sensor_x=as_array(sensor_x),
        sensor_f=as_array(sensor_f),
        sensor_g=as_array(sensor_g),
        sensor_scale=as_array(scale),
        force_caps=as_array(caps),
        delay=jnp.asarray(delay, jnp.int32),
        story_heights=as_array(heights),
        peak_drift_ratio=as_array(peak_drift_ratio),
        peak_acceleration=as_array(peak_acceleration),
        reward_weights=as_array(config.reward_weights),
        force_penalty=as_array(config.force_penalty),
        noise_rms=as_array(config.noise_rms),
        correction_scale=as_array(config.correction_scale),
        base=BaseLaw(**{k: as_array(v) for k, v in law.items()}),
        predict_phi=as_array(predict_phi),
        predict_pending=as_array(predict_pending),
        state_scale=as_array(np.where(state_peaks > 0, state_peaks, 1.0)),
    )


def prediction_operators(phi, gamma_f, delay: int, d_max: int):
    """Host float64 ``(phi^delay, G)``: the state ``delay`` steps ahead is ``phi^delay x + c @ G``
    (zero ground ahead), ``c`` the commands in flight flattened soonest first, each slot's
    ``n_devices`` block ``G[j] = (phi^(delay-1-j) gamma_f)^T`` [per N] for j < delay, zero beyond."""
    phi, gamma_f = np.asarray(phi, np.float64), np.asarray(gamma_f, np.float64)
    n_x, n_dev = gamma_f.shape
    g = np.zeros((d_max, n_dev, n_x))
    power = np.eye(n_x)  # phi^k, k = 0 .. delay-1
    for k in range(delay):
        g[delay - 1 - k] = (power @ gamma_f).T
        power = phi @ power
    return power, g.reshape(d_max * n_dev, n_x)


def without_base_law(params: BuildingEnvParams) -> BuildingEnvParams:
    """``params`` with the base law's feedback zeroed: a zero action then commands zero force, so a
    residual env runs as the uncontrolled building (its estimator still runs, on nothing it acts on).
    A plain env's params come back unchanged in value."""
    return params.replace(base=params.base.replace(feedback=jnp.zeros_like(params.base.feedback)))


def base_law_from_lqg(controller, d_max_steps: int) -> dict:
    """The arrays of :class:`BaseLaw` (float64) from a :class:`jaxrl_delay.baselines.lqg.LQGController`
    designed for this env's sensors, delay and control step: its feedback's in-flight columns are
    zero-padded from its own delay to ``d_max_steps``."""
    kf, model, fb = controller.kalman, controller.model, controller.feedback
    n_x, n_dev = model.gamma_f.shape
    d = fb.delay_steps
    if d > d_max_steps:
        raise ValueError(f"base_law: the LQG is designed for {d} steps of delay, more than d_max_steps = {d_max_steps}")
    feedback = np.zeros((n_dev, n_x + d_max_steps * n_dev))
    feedback[:, :n_x + d * n_dev] = fb.gain
    return {"c": kf.c, "d": kf.d, "gain": kf.gain, "disturbance_gain": kf.disturbance_gain,
            "gamma_g1": model.gamma_g1, "phi": model.phi, "gamma_f": model.gamma_f, "gamma_w": model.gamma_w,
            "feedback": feedback}


def _checked_base_law(law: dict | None, building: Building, config: BuildingEnvConfig, n_sensors: int) -> dict:
    n_x, n_dev, d_max = 2 * building.n_floors, building.n_devices, int(config.d_max_steps)
    shapes = {"c": (n_sensors, n_x), "d": (n_sensors, n_dev), "gain": (n_x, n_sensors),
              "disturbance_gain": (n_sensors,), "gamma_g1": (n_x,), "phi": (n_x, n_x), "gamma_f": (n_x, n_dev),
              "gamma_w": (n_x,), "feedback": (n_dev, n_x + d_max * n_dev)}
    needs = config.residual or config.observe_predicted
    if law is None:
        if needs:
            raise ValueError("base_law: a residual env (residual=True) needs its base law, a predicting env "
                             "(observe_predicted=True) its estimator")
        return {k: np.zeros(shape) for k, shape in shapes.items()}
    if not needs:
        raise ValueError("base_law: only a residual env (residual=True) or a predicting env "
                         "(observe_predicted=True) has a base law")
    for k, shape in shapes.items():
        value = np.asarray(law.get(k), np.float64) if k in law else None
        if value is None or value.shape != shape or not np.all(np.isfinite(value)):
            raise ValueError(f"base_law[{k!r}]: needs a finite array of shape {shape}, got "
                             f"{None if value is None else value.shape}")
    return {k: np.asarray(law[k], np.float64) for k in shapes}


def make_building_env(building: Building, config: BuildingEnvConfig) -> BuildingEnv:
    """The static env for ``building`` under ``config`` (sensor indices checked against it)."""
    check_against(building, config)
    return BuildingEnv(
        n_floors=building.n_floors,
        n_devices=building.n_devices,
        episode_steps=int(config.episode_steps),
        d_max_steps=int(config.d_max_steps),
        n_sensors=int(sensor_matrices(building, config)[0].shape[0]),
        lagged=config.actuator_lag_s is not None,
        noisy=config.noise_rms > 0,
        observe_pending=config.observe_pending,
        observe_predicted=config.observe_predicted,
        residual=config.residual,
    )
