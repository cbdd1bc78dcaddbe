"""The structural-control environment: one plant under delayed actuation, as pure JAX functions.

gymnax-style: an :class:`Env` holds only static facts (shapes and which forms of reward,
observation and base law it has); everything physical lives in an :class:`EnvParams` pytree, so
runs with different delays, ground motions, caps or reward weights are one vmapped program.

Plant (SI units): a :class:`~jaxrl_delay.physics.plant.Plant`, ``M u'' + C u' + K u = -M r ag +
D f`` with floor displacements u [m] relative to the ground, ground acceleration ag [m/s^2] and
device forces f [N], in the state x = [u, u'] (2n,). With ``actuator_lag_s = tau`` [s] each
device is a first-order actuator, ``f' = (f_cmd - f) / tau``, whose force is appended to the
state: x = [u, u', f].

One environment step is one control step of ``control_dt`` seconds:

1. the action a in [-1, 1]^n_devices commands ``clip(a, -1, 1) * caps`` [N] (the discrete
   adapter, :mod:`jaxrl_delay.envs.discrete`, commands one of a list of force levels instead);
   a residual env corrects its base law with it (below);
2. the command enters the delay line; the command that acts over this step is the one issued
   ``delay`` steps ago (zero before any has arrived);
3. the plant advances exactly (matrix exponential, the lag's states included) with that
   command held over the step and the ground acceleration linear (or held) between the record
   samples inside the step;
4. the reward and the observation are computed at the end of the step. Without a lag the force
   in the readings is the one that acted during the step (its left limit); with a lag the force
   is a state and continuous. Episodes end only by the time limit (``truncated``).

Two forms of reward and observation, static facts of the env chosen by the config's type:

* :class:`EnvConfig`, the paper's (``reward_form = observation_form = "response"``): the monitored floor's
  ``w . (1 - |(u, v, a)| / (u, v, a)_max) - penalty |f|``, the maxima the uncontrolled peaks, and
  the observation ``(u, u-1, u-2, v, a, ag)`` over those peaks;
* :class:`BuildingEnvConfig`, the benchmark building's (``"drift_acceleration"``, ``"sensors"``):
  ``w_drift (1 - max_i |d_i / h_i| / q_drift) + w_acc (1 - max_j |a_j| / q_acc) - penalty sum_k
  |f_k| / cap_k`` over every story drift d_i and absolute floor acceleration a_j, q the peaks of
  those maxima uncontrolled (``reward_criteria = "peak"``, the per-step form of J1 and J2), or
  ``w_drift (1 - max_i (d_i / h_i)^2 / s_drift) + w_acc (1 - max_j a_j^2 / s_acc) - ...`` with s the
  uncontrolled means over the episode of those squared maxima (``"normed"``, the mean-square form of
  the normed criteria J4 and J5: an episode's mean term is 1 minus its mean square over the
  uncontrolled one); the observation the chosen sensors, each over its uncontrolled peak,
  with white Gaussian noise of ``noise_rms`` drawn from the step's key.

Either observation may append the commands in flight (``observe_pending``: d_max_steps x
n_devices, soonest first, zero beyond the delay, over a force scale) and the predicted state
(``observe_predicted``): the state carried ``delay`` steps ahead through the commands in flight
with zero ground motion ahead, ``phi^d x + sum_j phi^(d-1-j) gamma_f c_j`` (the Smith
predictor's state). The response form predicts from the exact state and shows the monitored
floor's (u, v); the sensors form predicts from the Kalman estimate of the LQG's filter on the
env's own readings (noise included) and shows the whole [u, u'].

Residual (``residual=True``, continuous actions): the action corrects a base law, the env
commanding ``clip(s clip(a, -1, 1) caps + base, -caps, caps)`` (s the correction's reach,
``correction_scale``; residual policy learning, Silver et al. 2018). The base law is the state
feedback ``-base_gain @ x_pred`` on the exactly predicted state (``estimator = "state"``: the
paper's face, a tuned LQR) or an LQG on the sensors (``estimator = "kalman"``, :class:`BaseLaw`,
exported from :class:`jaxrl_delay.baselines.lqg.LQGController` by :func:`base_law_from_lqg`,
so a zero action is that controller, step for step), or on the building face a fixed discrete
compensator on sensors of its own (``residual_base = "sample_lqg"``, :class:`SampleLaw`: the
benchmark's sample controller, :func:`sample_law_from_controller`; its command enters the delay
line like any other, so the extra delay delays it).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from ..physics.ground_motion import GroundMotion
from ..physics.plant import Plant
from ..physics.response import discretise, ground_windows, recurse, substeps_for
from ..physics.sensors import Sensors, measurement_matrices
from . import delay as delay_line
from .contract import is_whole

FORCE_UNITS = {"N": 1.0, "kN": 1e3}
RESPONSE, DRIFT_ACCELERATION, SENSORS = "response", "drift_acceleration", "sensors"
NORMED_DRIFT_ACCELERATION = "normed_drift_acceleration"  # the building face's mean-square (J4, J5) reward
REWARD_CRITERIA = {"peak": DRIFT_ACCELERATION, "normed": NORMED_DRIFT_ACCELERATION}  # BuildingEnvConfig's choice
STATE, KALMAN = "state", "kalman"
LQG_BASE, SAMPLE_BASE = "lqg", "sample_lqg"  # the building face's residual base laws


def _finite_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) \
        and math.isfinite(float(value))


def _bad(field, value, why):
    raise ValueError(f"env.{field}: {why}, got {value!r}")


class _Steps:
    """The checks and the delay conversion the env configs share (a mixin without fields)."""

    def _check_steps(self) -> None:
        if not (_finite_number(self.control_dt) and self.control_dt > 0):
            _bad("control_dt", self.control_dt, "must be a positive number of seconds")
        for field, least in (("episode_steps", 1), ("d_max_steps", 0)):
            value = getattr(self, field)
            if not is_whole(value) or value < least:
                _bad(field, value, f"must be a whole number >= {least}")
        for field in ("observe_pending", "observe_predicted", "residual"):
            if not isinstance(getattr(self, field), (bool, np.bool_)):
                _bad(field, getattr(self, field), "must be True or False")
            object.__setattr__(self, field, bool(getattr(self, field)))
        if not (_finite_number(self.force_penalty) and self.force_penalty >= 0):
            _bad("force_penalty", self.force_penalty, "must be a number >= 0 (it is a penalty)")

    def _check_noise_and_building_weights(self) -> None:
        """A building face's sensor noise and its two reward weights (drift ratio, absolute acceleration)."""
        if not (_finite_number(self.noise_rms) and self.noise_rms >= 0):
            _bad("noise_rms", self.noise_rms, "must be a number >= 0 (relative to each sensor's peak)")
        weights = tuple(self.reward_weights) if isinstance(self.reward_weights, (tuple, list)) else None
        if weights is None or len(weights) != 2 or not all(_finite_number(w) for w in weights):
            _bad("reward_weights", self.reward_weights, "needs 2 finite weights (drift ratio, absolute acceleration)")
        object.__setattr__(self, "reward_weights", tuple(float(w) for w in weights))

    def delay_steps(self, delay_s: float) -> int:
        """A delay [s] as whole control steps, refusing one that is negative, not a whole number
        of steps, not shorter than the episode or longer than ``d_max_steps``."""
        delay_s = float(delay_s)
        if not math.isfinite(delay_s) or delay_s < 0:
            raise ValueError(f"delay: must be non-negative and finite, got {delay_s!r} s")
        steps = delay_s / self.control_dt
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise ValueError(f"delay: {delay_s!r} s is not a whole number of control steps of {self.control_dt} s")
        steps = int(round(steps))
        if steps >= self.episode_steps:
            raise ValueError(f"delay: {delay_s!r} s ({steps} steps) is not shorter than the episode "
                             f"({self.episode_steps} steps = {self.episode_steps * self.control_dt:g} s)")
        if steps > self.d_max_steps:
            raise ValueError(f"delay: {delay_s!r} s ({steps} steps) exceeds env.d_max_steps = {self.d_max_steps}")
        return steps


@dataclasses.dataclass(frozen=True)
class EnvConfig(_Steps):
    """The paper's face of the env (response reward and observation). Defaults follow the paper
    where it is explicit.

    control_dt [s]: the sensor/control interval (paper: 100 Hz). episode_steps: control steps
    per episode (paper: 6000, i.e. 60 s; the record is padded with zeros, i.e. free
    vibration, or trimmed). d_max_steps: the longest delay the program can hold (static).
    action: ``"discrete"`` (an action is an index into the force levels, through
    :class:`~jaxrl_delay.envs.discrete.DiscreteForces`) or ``"continuous"`` (an action is a float
    array of shape ``(1,)`` in [-1, 1] and commands ``clip(a, -1, 1) * force_max``; ``n_actions``
    and ``force_levels`` are then ignored). force_max [N] and n_actions: evenly spaced force levels
    in [-force_max, force_max], unless ``force_levels`` [N] lists them. reward_weights: weights of
    the displacement, velocity and acceleration terms. force_penalty per ``force_unit`` of |force|
    (see README: the paper's 0.005 per N outweighs the whole response reward at 600 N, so the
    default is per kN). penalise: ``"applied"`` (the force acting on the structure, the paper's
    "actuation force at time t") or ``"commanded"``. acceleration: ``"absolute"`` or
    ``"relative"`` acceleration in the state and reward. ground_interpolation: ``"linear"`` or
    ``"hold"`` between record samples. observe_pending, observe_predicted: see the module
    docstring. normalise_observation: divide the observation by the uncontrolled peaks (the paper
    does not say; raw SI values are ~1e-2 and train poorly). residual (continuous only): an action
    corrects the state feedback ``-base_gain @ x_pred`` (``EnvParams.base_gain``, zero unless set).
    """

    control_dt: float = 0.01
    episode_steps: int = 6000
    d_max_steps: int = 1000
    action: str = "discrete"
    force_max: float = 10e3
    n_actions: int = 11
    force_levels: tuple[float, ...] | None = None
    reward_weights: tuple[float, float, float] = (1.0, 1.0, 1.0)
    force_penalty: float = 0.005
    force_unit: str = "kN"
    penalise: str = "applied"
    acceleration: str = "relative"
    ground_interpolation: str = "linear"
    observe_pending: bool = False
    observe_predicted: bool = False
    normalise_observation: bool = True
    residual: bool = False

    def __post_init__(self):
        self._check_steps()
        if self.action not in ("discrete", "continuous"):
            _bad("action", self.action, "must be 'discrete' or 'continuous'")
        if not (math.isfinite(self.force_max) and self.force_max >= 0) and (self.continuous or not self.force_levels):
            _bad("force_max", self.force_max, "must be non-negative")  # the continuous range, or the levels'
        if self.force_levels is not None:
            if len(self.force_levels) == 0:
                _bad("force_levels", self.force_levels, "must list at least one force")
            if not all(math.isfinite(f) for f in self.force_levels):
                _bad("force_levels", self.force_levels, "must be finite")
        elif self.n_actions < 1:
            _bad("n_actions", self.n_actions, "must be at least 1")
        if len(self.reward_weights) != 3:
            _bad("reward_weights", self.reward_weights, "needs 3 weights (displacement, velocity, acceleration)")
        for field, allowed in (("force_unit", tuple(FORCE_UNITS)), ("penalise", ("applied", "commanded")),
                               ("acceleration", ("absolute", "relative")),
                               ("ground_interpolation", ("linear", "hold"))):
            if getattr(self, field) not in allowed:
                _bad(field, getattr(self, field), f"must be one of {sorted(allowed)}")
        if self.residual and not self.continuous:
            _bad("action", self.action, "a residual action corrects a continuous force: needs 'continuous'")

    @property
    def continuous(self) -> bool:
        """Whether actions are float arrays in [-1, 1] scaled by ``force_max`` (``action="continuous"``)."""
        return self.action == "continuous"

    @property
    def levels(self) -> np.ndarray:
        """The force of each discrete action [N]. For a continuous env, the two ends of its range,
        ``[-force_max, force_max]``, so code that reads the levels (their peak, their count) works."""
        if self.continuous:
            return np.array([-self.force_max, self.force_max], dtype=np.float64)
        if self.force_levels is not None:
            return np.asarray(self.force_levels, dtype=np.float64)
        if self.n_actions == 1:
            return np.zeros(1)
        return np.linspace(-self.force_max, self.force_max, self.n_actions)


@dataclasses.dataclass(frozen=True)
class BuildingEnvConfig(_Steps):
    """The benchmark building's face of the env (drift/acceleration reward, sensors; see the module
    docstring).

    control_dt [s], episode_steps, d_max_steps: as :class:`EnvConfig`. actuator_lag_s: None
    (forces follow their commands at once) or the first-order lag's time constant tau [s].
    accelerometer_floors: 0-based floors with absolute accelerometers (None: every floor).
    drift_stories: 0-based stories with drift sensors (story 0 joins the ground to floor 0).
    observe_ground: append the ground acceleration. full_state: observe the state x (u [m], u'
    [m/s], with a lag the actuator forces over their caps) instead of the accelerometers and drift
    sensors (then leave those two unset). noise_rms [-]: measurement noise relative to each
    sensor's uncontrolled peak (0: none). reward_weights: (w_drift, w_acc). force_penalty: reward
    lost per unit of sum_k |f_k| / cap_k. observe_pending, observe_predicted (the estimator's
    arrays are then given to :func:`make_params`), residual: see the module docstring.
    correction_scale (0, 1]: the correction's reach as a fraction of each device's cap (residual only).
    residual_base: the law a residual corrects, ``"lqg"`` (:class:`BaseLaw`, on the env's sensors) or
    ``"sample_lqg"`` (:class:`SampleLaw`, a fixed compensator on its own accelerometers).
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
    residual_base: str = LQG_BASE
    reward_criteria: str = "peak"

    def __post_init__(self):
        self._check_steps()
        if self.residual_base not in (LQG_BASE, SAMPLE_BASE):
            _bad("residual_base", self.residual_base, f"must be one of {[LQG_BASE, SAMPLE_BASE]}")
        if self.reward_criteria not in REWARD_CRITERIA:
            _bad("reward_criteria", self.reward_criteria, f"must be one of {list(REWARD_CRITERIA)}")
        if self.actuator_lag_s is not None and not (_finite_number(self.actuator_lag_s) and self.actuator_lag_s > 0):
            _bad("actuator_lag_s", self.actuator_lag_s, "must be None or a positive time constant [s]")
        if self.accelerometer_floors is not None:
            object.__setattr__(self, "accelerometer_floors",
                               _indices("accelerometer_floors", self.accelerometer_floors))
        object.__setattr__(self, "drift_stories", _indices("drift_stories", self.drift_stories))
        for field in ("observe_ground", "full_state"):
            if not isinstance(getattr(self, field), (bool, np.bool_)):
                _bad(field, getattr(self, field), "must be True or False")
            object.__setattr__(self, field, bool(getattr(self, field)))
        if self.full_state and (self.accelerometer_floors or self.drift_stories):
            raise ValueError(
                f"env.full_state: observes the state instead of the sensors, so leave "
                f"env.accelerometer_floors and env.drift_stories unset; got full_state=True with "
                f"accelerometer_floors={self.accelerometer_floors!r}, drift_stories={self.drift_stories!r}"
            )
        if not self.full_state and self.accelerometer_floors == () and not self.drift_stories \
                and not self.observe_ground:
            _bad("accelerometer_floors", self.accelerometer_floors,
                 "the observation would hold no sensor (no accelerometer, drift sensor, ground or state)")
        self._check_noise_and_building_weights()
        if not (_finite_number(self.correction_scale) and 0 < self.correction_scale <= 1):
            _bad("correction_scale", self.correction_scale, "must be in (0, 1], a fraction of each device's cap")
        if self.correction_scale != 1 and not self.residual:
            _bad("correction_scale", self.correction_scale,
                 "scales a residual's correction: set residual=lqg or sample_lqg, or leave it at 1")

    @property
    def runs_lqg(self) -> bool:
        """Whether the env runs the LQG's Kalman filter: to command (residual on the LQG) or to predict."""
        return self.observe_predicted or (self.residual and self.residual_base == LQG_BASE)

    @property
    def runs_sample(self) -> bool:
        """Whether a residual corrects the fixed compensator (:class:`SampleLaw`)."""
        return self.residual and self.residual_base == SAMPLE_BASE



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
class SampleLaw:
    """A residual env's fixed discrete compensator on accelerometers of its own (SI units): the
    benchmark's sample controller without its converters' quantisation (:func:`sample_law_from_controller`).

    At step k it commands ``clip(c @ z_k, -caps, caps)`` [N] (its state only: no feedthrough, one
    sample of latency); it then reads ``y_k = clip(sensor_x x_k + sensor_f f_k + sensor_g ag_k + noise,
    -sensor_range, sensor_range)`` [m/s^2] at t_k, f_k the force acting over step k (the command
    issued ``delay`` steps earlier), and steps ``z_(k+1) = a z_k + b y_k``. In a noisy env each
    reading has white Gaussian noise of ``noise_rms`` times ``noise_scale``.
    """

    a: jnp.ndarray  # (n_c, n_c)
    b: jnp.ndarray  # (n_c, n_readings) per m/s^2
    c: jnp.ndarray  # (n_devices, n_c) N per unit of z
    sensor_x: jnp.ndarray  # (n_readings, n_x)
    sensor_f: jnp.ndarray  # (n_readings, n_devices) per N
    sensor_g: jnp.ndarray  # (n_readings,) per m/s^2 of ground acceleration
    sensor_range: jnp.ndarray  # () m/s^2: the A/D converters' saturation
    noise_scale: jnp.ndarray  # (n_readings,) m/s^2: each reading's uncontrolled peak on the reference motion


@struct.dataclass
class EnvParams:
    """Everything physical about one run, as arrays (a pytree; vmappable over runs).

    Over one control step ``x' = phi x + gamma_f f + gamma_g @ ground_windows[t]``, f the command
    acting over the step [N] (with a lag, the actuators' target) and ``ground_windows[t]`` the
    record samples [m/s^2] inside step t, both ends included. Each reading is ``R_x x + R_f f +
    R_g ag``; with a lag the force is in x and the ``_f`` matrices are zero and unused. Fields a
    form does not read hold zeros.
    """

    phi: jnp.ndarray  # (n_x, n_x)
    gamma_f: jnp.ndarray  # (n_x, n_devices) per N; every force matrix drops its device axis for one device
    gamma_g: jnp.ndarray  # (n_x, S+1) per m/s^2
    ground_windows: jnp.ndarray  # (T, S+1) m/s^2
    # out_*: rows displacement, velocity, relative, absolute acceleration (response form); the
    # drift_acceleration form keeps the absolute row only, (1, ...), so a step reads it unsliced.
    out_x: jnp.ndarray  # (4, n, n_x) or (1, n, n_x), from x
    out_f: jnp.ndarray  # (4, n, n_devices) or (1, n, n_devices), from the held force (per N)
    out_g: jnp.ndarray  # (4, n) or (1, n), from the ground acceleration
    drift_u: jnp.ndarray  # (n, n): story drifts [m] from the floor displacements
    force_levels: jnp.ndarray  # (A,) N, the discrete adapter's; continuous: [-cap, cap] of device 0
    force_caps: jnp.ndarray  # (n_devices,) N: an action a commands clip(a, -1, 1) * force_caps
    delay: jnp.ndarray  # int32, control steps
    reward_weights: jnp.ndarray  # (3,) response (u, v, a); (2,) drift ratio, absolute acceleration
    reward_scale: jnp.ndarray  # the uncontrolled peaks: (3,) u [m], v [m/s], a [m/s^2]; (2,) q_drift, q_acc
    force_penalty: jnp.ndarray  # response: per N of |f|; drift_acceleration: per unit of sum |f_k| / cap_k
    penalise_commanded: jnp.ndarray  # 1.0: penalise the command; 0.0: the applied force (response form)
    story_heights: jnp.ndarray  # (n,) m
    sensor_x: jnp.ndarray  # (n_sensors, n_x)
    sensor_f: jnp.ndarray  # (n_sensors, n_devices)
    sensor_g: jnp.ndarray  # (n_sensors,) per m/s^2 of ground acceleration
    sensor_scale: jnp.ndarray  # observation divisors: (6,) response form, (n_sensors,) each sensor's peak
    noise_rms: jnp.ndarray  # relative to sensor_scale
    command_scale: jnp.ndarray  # N, divisors of the commands in flight in the observation, shaped like a command
    predict_phi: jnp.ndarray  # (2n, 2n) phi^delay: the state `delay` steps ahead, unforced
    predict_pending: jnp.ndarray  # (d_max * n_devices, 2n) commands in flight (soonest first) -> the prediction
    state_scale: jnp.ndarray  # (2n,) divisors of the predicted state in the observation (sensors form)
    base_gain: jnp.ndarray  # (2n,) N per unit of state: the state-feedback base law -base_gain @ x_pred
    correction_scale: jnp.ndarray  # a residual's correction reach, a fraction of each cap
    base: BaseLaw  # the LQG base law and estimator (sensors form; zeros otherwise)
    sample: SampleLaw | None = None  # the fixed compensator a residual corrects (residual_base="sample_lqg")
    monitored: int = struct.field(pytree_node=False, default=0)
    acceleration_row: int = struct.field(pytree_node=False, default=2)  # out_x row: 2 relative, 3 absolute

    @property
    def response_max(self):
        """The response form's reward normalisers: uncontrolled peaks of u [m], v [m/s], a [m/s^2]."""
        return self.reward_scale


@struct.dataclass
class BaseLawState:
    """The LQG's memory: the readings at this state, its prior of the shifted state and the
    command that acted over the last step."""

    reading: jnp.ndarray  # (n_sensors,) in the sensors' units
    prior: jnp.ndarray  # (2n,)
    held: jnp.ndarray  # N, shaped like a command


@struct.dataclass
class EnvState:
    x: jnp.ndarray  # (n_x,) [u, u'] and, with a lag, the actuator forces [N]
    u_prev: jnp.ndarray  # (2,) the monitored floor's displacement one and two steps ago [m]
    force_applied: jnp.ndarray  # N acting on the plant at the end of the last step, shaped like a command
    line: delay_line.DelayLine  # commands [N], (d_max + 1,) for one device, else (d_max + 1, n_devices)
    t: jnp.ndarray  # int32 control step
    base: BaseLawState | None  # None unless the env estimates (Env.estimates)
    sample: jnp.ndarray | None = None  # (n_c,) the compensator's state z (Env.runs_sample), else None


@dataclasses.dataclass(frozen=True)
class Env:
    """Static facts of the env: shapes and which forms it has (hashable, safe as a jit static).

    ``column_sum_max``: the widest matrix-vector product written as unrolled column sums (None:
    every one). XLA:CPU runs those tiny products as fused elementwise code, faster than a dot
    (benchmarks/); past a few columns the unrolled sum grows the program and a dot is as fast.
    """

    n_floors: int
    n_devices: int
    episode_steps: int
    d_max_steps: int
    n_sensors: int  # the observation's leading block: 6 (response form) or the sensors' count
    reward_form: str = RESPONSE  # or DRIFT_ACCELERATION
    observation_form: str = RESPONSE  # or SENSORS
    estimator: str = STATE  # the base law and predictor: the exact state, or KALMAN on the sensors
    lagged: bool = False
    noisy: bool = False
    observe_pending: bool = False
    observe_predicted: bool = False
    residual: bool = False
    column_sum_max: int | None = None
    residual_base: str = LQG_BASE  # a residual's base law (KALMAN estimator): the LQG or SAMPLE_BASE

    n_dof = property(lambda self: self.n_floors)
    continuous = True  # a float action per device; the discrete adapter says False

    @property
    def action_dim(self) -> int:
        """One action entry per device (:func:`jaxrl_delay.envs.contract.action_dim_of`)."""
        return self.n_devices

    @property
    def estimates(self) -> bool:
        """Whether the env runs the LQG's Kalman filter (its residual, or its predicted observation)."""
        lqg_residual = self.residual and self.residual_base == LQG_BASE
        return self.estimator == KALMAN and (self.observe_predicted or lqg_residual)

    @property
    def runs_sample(self) -> bool:
        """Whether a residual corrects the fixed compensator (:class:`SampleLaw`) instead of the LQG."""
        return self.estimator == KALMAN and self.residual and self.residual_base == SAMPLE_BASE

    @property
    def n_state(self) -> int:
        return 2 * self.n_floors + (self.n_devices if self.lagged else 0)

    @property
    def observation_size(self) -> int:
        predicted = 2 if self.observation_form == RESPONSE else 2 * self.n_floors
        return (self.n_sensors + (self.d_max_steps * self.n_devices if self.observe_pending else 0)
                + (predicted if self.observe_predicted else 0))

    @property
    def delay_free_size(self) -> int:
        """The leading observation entries that hold the plant's own readings, before the commands
        in flight (:class:`jaxrl_delay.envs.contract.HasDelayFreeState`)."""
        return self.n_sensors

    def delay_of(self, params: EnvParams):
        """The run's delay [control steps] (traced)."""
        return params.delay

    @property
    def _entry(self) -> tuple[int, ...]:
        """The shape of a force or command inside a step: a scalar for one device, else (n_devices,)."""
        return () if self.n_devices == 1 else (self.n_devices,)

    def _force_term(self, matrix, force):
        """``matrix @ force`` for a force shaped like :attr:`_entry` (a one-device plant's force
        matrices have no device axis, see :func:`make_params`)."""
        return matrix * force if jnp.ndim(force) == 0 else self._mv(matrix, force)

    def _in_flight(self, line, params: EnvParams, scale=None):
        """The commands in flight [N] (d_max_steps * n_devices,), soonest first, over ``scale``."""
        pending = delay_line.pending(line, params.delay)
        if self.n_devices == 1:
            return pending if scale is None else pending / scale
        return (pending if scale is None else pending / scale).reshape(-1)

    def _mv(self, a, x):
        if self.column_sum_max is not None and x.shape[0] > self.column_sum_max:
            return jnp.dot(a, x)
        return _matvec(a, x)

    def reset(self, key, params: EnvParams):
        dtype = params.phi.dtype
        zeros = lambda *shape: jnp.zeros(shape, dtype)  # noqa: E731
        state = EnvState(
            x=zeros(self.n_state), u_prev=zeros(2), force_applied=zeros(*self._entry),
            line=delay_line.full(self.d_max_steps, zeros(*self._entry)), t=jnp.zeros((), jnp.int32),
            base=BaseLawState(reading=zeros(self.n_sensors), prior=zeros(2 * self.n_floors),
                              held=zeros(*self._entry)) if self.estimates else None,
            sample=zeros(params.sample.a.shape[0]) if self.runs_sample else None,
        )
        obs = self.observation(key, state, params)
        if self.estimates:
            state = state.replace(base=state.base.replace(reading=self._sensed(obs, params)))
        return obs, state

    def _ground_now(self, state: EnvState, params: EnvParams):
        # The sample at the start of step t; after the last step, the last window's far end.
        t = jnp.minimum(state.t, self.episode_steps - 1)
        row = params.ground_windows[t]
        return jnp.where(state.t < self.episode_steps, row[0], row[-1])

    def _readings(self, matrix_x, matrix_f, x, force):
        out = self._mv(matrix_x, x)
        return out if self.lagged else out + self._force_term(matrix_f, force)

    def outputs(self, x, force, ground, params: EnvParams) -> dict:
        """The plant's responses with ``force`` [N] acting: every floor's displacement [m], velocity
        [m/s] and absolute acceleration [m/s^2], and the relative acceleration (response form) or
        the story drifts [m] (drift_acceleration form)."""
        if self.reward_form == RESPONSE:
            resp = self._mv(params.out_x, x) + self._force_term(params.out_f, force) + params.out_g * ground
            return dict(zip(("displacement", "velocity", "relative_acceleration", "absolute_acceleration"), resp))
        n = self.n_floors
        return {"displacement": x[:n], "velocity": x[n:2 * n],
                "absolute_acceleration": self._readings(params.out_x[-1], params.out_f[-1], x, force),
                "drift": self._mv(params.drift_u, x[:n])}

    def observation(self, key, state: EnvState, params: EnvParams):
        """The observation of ``state`` (what :meth:`step` returns with it), noise from ``key``."""
        ground = self._ground_now(state, params)
        outputs = self.outputs(state.x, state.force_applied, ground, params)
        return self._observe(key, state.x, state.force_applied, ground, outputs, state.u_prev, state.line,
                             state.base, params)

    def _sensed(self, obs, params: EnvParams):
        """The sensors' readings in their own units, noise included: what the LQG measures."""
        return obs[:self.n_sensors] * params.sensor_scale

    def _observe(self, key, x, force, ground, outputs, u_prev, line, memory, params: EnvParams):
        """``memory``: the estimator's prior for this state (used by the Kalman prediction only)."""
        if self.observation_form == RESPONSE:
            m, resp = params.monitored, outputs
            acceleration = resp[("relative_acceleration", "absolute_acceleration")[params.acceleration_row - 2]]
            readings = jnp.stack([resp["displacement"][m], u_prev[0], u_prev[1], resp["velocity"][m],
                                  acceleration[m], ground]) / params.sensor_scale
        else:
            readings = (self._readings(params.sensor_x, params.sensor_f, x, force) + params.sensor_g * ground) \
                / params.sensor_scale
        if self.noisy:
            readings = readings + params.noise_rms * jax.random.normal(key, readings.shape, readings.dtype)
        parts = [readings]
        if self.observe_pending:
            parts.append(self._in_flight(line, params, params.command_scale))
        if self.observe_predicted:
            reading = readings * params.sensor_scale if self.estimator == KALMAN else None
            ahead = self.predicted_state(x, line, params, memory, reading)
            if self.observation_form == RESPONSE:  # the monitored floor's (u, v)
                m = params.monitored
                ahead = jnp.stack([_matvec(params.out_x[0, m], ahead), _matvec(params.out_x[1, m], ahead)])
                parts.append(ahead / params.sensor_scale[jnp.array([0, 3])])  # over the observed u and v's scales
            else:
                parts.append(ahead / params.state_scale)
        return parts[0] if len(parts) == 1 else jnp.concatenate(parts)

    def predicted_state(self, x, line, params: EnvParams, memory: BaseLawState | None = None, reading=None):
        """The state [u [m], u' [m/s]] (2n,) predicted for the step at which a command issued now
        first acts, if the ground stood still from now on: ``phi^d x + sum_j phi^(d-1-j) gamma_f
        c_j`` over the commands in flight c_j. From the exact state ``x`` (``estimator = "state"``)
        or from the Kalman estimate of ``memory`` updated with ``reading`` (the sensors in their units)."""
        in_flight = self._in_flight(line, params)
        if self.estimator == KALMAN:
            _, _, estimate = self._kalman_update(params.base, memory, reading)
            return jnp.dot(params.predict_phi, estimate) + jnp.dot(in_flight, params.predict_pending)
        return _matvec(params.predict_phi, x) + in_flight @ params.predict_pending

    def _kalman_update(self, law: BaseLaw, memory: BaseLawState, reading):
        """``(shifted estimate, ground estimate [m/s^2], state estimate)`` after one Kalman update of
        ``memory``'s prior with ``reading`` (the sensors in their units)."""
        innovation = reading - self._mv(law.c, memory.prior) - self._force_term(law.d, memory.held)
        shifted = memory.prior + jnp.dot(law.gain, innovation)
        ground = jnp.dot(law.disturbance_gain, innovation)
        return shifted, ground, shifted + law.gamma_g1 * ground

    def base_command(self, state: EnvState, params: EnvParams):
        """The base law's command [N] at ``state``: the state feedback on the predicted state, or the
        LQG's (one Kalman update from its readings, then the feedback on the estimate and the
        commands in flight, clipped to the caps), or the fixed compensator's (its state alone, clipped)."""
        if self.runs_sample:
            return jnp.clip(jnp.dot(params.sample.c, state.sample), -params.force_caps, params.force_caps)
        if self.estimator == STATE:
            return -jnp.dot(params.base_gain, self.predicted_state(state.x, state.line, params))
        _, _, estimate = self._kalman_update(params.base, state.base, state.base.reading)
        in_flight = self._in_flight(state.line, params)
        command = -jnp.dot(params.base.feedback, jnp.concatenate([estimate, in_flight]))
        return jnp.clip(command, -params.force_caps, params.force_caps)

    def commanded_force(self, action, params: EnvParams):
        """``clip(action, -1, 1) * caps`` [N] for an action of shape ``(n_devices,)``."""
        return clipped_command(action, self.action_dim, params.force_caps, "a continuous env")

    def step(self, key, state: EnvState, action, params: EnvParams):
        """Advance one control step. Returns (obs, state, reward, terminated, truncated, info)."""
        commanded = self.commanded_force(action, params).reshape(self._entry)
        if self.residual:  # static: a plain env's program is unchanged
            if self.estimator == KALMAN:  # the state feedback's correction has the whole reach
                commanded = params.correction_scale * commanded
            caps = params.force_caps.reshape(self._entry)
            commanded = jnp.clip(commanded + self.base_command(state, params).reshape(self._entry), -caps, caps)
        return self.step_command(key, state, commanded, params)

    def step_command(self, key, state: EnvState, commanded, params: EnvParams):
        """:meth:`step` with the commands [N] given, (n_devices,) or for one device a scalar: the delay
        line, the plant, the reward, the observation and the info."""
        commanded = jnp.reshape(commanded, self._entry)
        line = delay_line.push(state.line, commanded)
        arrived = delay_line.read(line, params.delay)
        window = params.ground_windows[jnp.minimum(state.t, self.episode_steps - 1)]
        x = self._mv(params.phi, state.x) + self._force_term(params.gamma_f, arrived) \
            + self._mv(params.gamma_g, window)
        n, m = self.n_floors, params.monitored
        applied = x[2 * n:].reshape(self._entry) if self.lagged else arrived
        out = self.outputs(x, applied, window[-1], params)
        if self.reward_form == RESPONSE:
            acceleration = out[("relative_acceleration", "absolute_acceleration")[params.acceleration_row - 2]]
            closeness = 1.0 - jnp.abs(jnp.stack([out["displacement"][m], out["velocity"][m], acceleration[m]])) \
                / params.reward_scale
            penalised = jnp.where(params.penalise_commanded > 0, jnp.abs(commanded), jnp.abs(applied))
            reward = _matvec(params.reward_weights, closeness) - params.force_penalty * penalised  # one device
        else:
            worst = jnp.stack([jnp.max(jnp.abs(out["drift"]) / params.story_heights),
                               jnp.max(jnp.abs(out["absolute_acceleration"]))])
            if self.reward_form == NORMED_DRIFT_ACCELERATION:  # static: the peak form's program is unchanged
                worst = worst * worst
            closeness = 1.0 - worst / params.reward_scale
            usage = jnp.sum(jnp.abs(applied) / params.force_caps)
            reward = jnp.sum(params.reward_weights * closeness) - params.force_penalty * usage
        memory = state.base
        if self.estimates:
            law = params.base
            shifted, ground_estimate, _ = self._kalman_update(law, state.base, state.base.reading)
            memory = memory.replace(prior=self._mv(law.phi, shifted) + self._force_term(law.gamma_f, arrived)
                                    + law.gamma_w * ground_estimate, held=arrived)
        sample = self._sample_step(key, state, arrived, window[0], params) if self.runs_sample else None
        new_state = EnvState(x=x, u_prev=jnp.stack([state.x[m], state.u_prev[0]]), force_applied=applied,
                             line=line, t=state.t + 1, base=memory, sample=sample)
        info = out | {
            "force_applied": applied,
            "force_commanded": commanded,
            "ground_acceleration": window[-1],
        }
        # The step's own responses are the next observation's (ground_windows[t+1][0] == window[-1]).
        obs = self._observe(key, x, applied, window[-1], out, new_state.u_prev, line, memory,
                            params)
        if self.estimates:
            new_state = new_state.replace(base=memory.replace(reading=self._sensed(obs, params)))
        truncated = new_state.t >= self.episode_steps
        return obs, new_state, reward, jnp.zeros((), bool), truncated, info

    def _sample_step(self, key, state: EnvState, arrived, ground, params: EnvParams):
        """The compensator's next state: it reads its accelerometers at the step's start, ``state.x``
        with ``arrived`` [N] acting (with a lag the force is in the state) and the ground ``ground``
        [m/s^2], noise from a stream of ``key`` apart from the observation's."""
        law = params.sample
        reading = self._readings(law.sensor_x, law.sensor_f, state.x, arrived) + law.sensor_g * ground
        if self.noisy:
            noise = jax.random.normal(jax.random.fold_in(key, 1), reading.shape, reading.dtype)
            reading = reading + params.noise_rms * law.noise_scale * noise
        reading = jnp.clip(reading, -law.sensor_range, law.sensor_range)
        return jnp.dot(law.a, state.sample) + jnp.dot(law.b, reading)

    def step_metrics(self, info, params: EnvParams) -> dict:
        """Per-step magnitudes whose episode maxima the trainer logs
        (:class:`jaxrl_delay.envs.contract.HasStepMetrics`): the monitored floor's responses (response
        reward), or the worst story drift ratio [-], the worst absolute floor acceleration [m/s^2]
        and the largest device force [N]."""
        if self.reward_form == RESPONSE:
            m = params.monitored
            metrics = {k: jnp.abs(info[k][m]) for k in
                       ("displacement", "velocity", "absolute_acceleration", "relative_acceleration")}
            return metrics | {"force": jnp.max(jnp.abs(info["force_applied"]))}
        return {
            "drift_ratio": jnp.max(jnp.abs(info["drift"]) / params.story_heights),
            "absolute_acceleration": jnp.max(jnp.abs(info["absolute_acceleration"])),
            "force": jnp.max(jnp.abs(info["force_applied"])),
        }


def _matvec(a, x):
    """``a @ x`` over the last axis, written as a sum of columns (see :class:`Env`'s ``column_sum_max``)."""
    total = a[..., 0] * x[0]
    for j in range(1, x.shape[0]):
        total = total + a[..., j] * x[j]
    return total


# --------------------------------------------------------------------------------------
# Host side: the exact model, the sensors and the normalisers (float64)
# --------------------------------------------------------------------------------------


def prediction_operators(phi, gamma_f, delay: int, d_max: int):
    """Host float64 ``(phi^delay, G)``: the state ``delay`` steps ahead is ``phi^delay x + c @ G``
    (zero ground ahead), ``c`` the commands in flight flattened soonest first, each slot's
    ``n_devices`` block ``G[j] = (phi^(delay-1-j) gamma_f)^T`` [per N] for j < delay, zero beyond.
    ``gamma_f`` is (n_x, n_devices), or (n_x,) for one device."""
    phi = np.asarray(phi, np.float64)
    gamma_f = np.asarray(gamma_f, np.float64).reshape(phi.shape[0], -1)
    n_x, n_dev = gamma_f.shape
    g = np.zeros((d_max, n_dev, n_x))
    power = np.eye(n_x)  # phi^k, k = 0 .. delay-1
    for k in range(delay):
        g[delay - 1 - k] = (power @ gamma_f).T
        power = phi @ power
    return power, g.reshape(d_max * n_dev, n_x)


def _step_model(plant: Plant, motion: GroundMotion, config, interpolation: str = "linear", lag=None):
    """The exact control step and the ground windows (T, S+1) of ``motion``, zero-padded."""
    substeps = substeps_for(motion.dt, config.control_dt)
    model = discretise(plant, config.control_dt, substeps, interpolation, lag)
    return model, ground_windows(motion, config.control_dt, substeps, int(config.episode_steps))


def output_arrays(plant: Plant, lagged: bool = False):
    """``(out_x, out_f, out_g)``, (4, n, n_x), (4, n, n_devices), (4, n): every floor's displacement,
    velocity, relative and absolute acceleration from the state, the held force and the ground
    (:meth:`~jaxrl_delay.physics.plant.Plant.output_matrices`). With a lag the forces are states:
    their columns move from ``out_f`` into ``out_x``."""
    outputs = plant.output_matrices()
    names = ("displacement", "velocity", "relative_acceleration", "absolute_acceleration")
    out_x, out_f, out_g = (np.stack([outputs[k][i] for k in names]) for i in range(3))
    if lagged:
        return np.concatenate([out_x, out_f], axis=-1), np.zeros_like(out_f), out_g
    return out_x, out_f, out_g


def uncontrolled_peaks(phi, gamma_g, windows, out_x, out_g, monitored, acceleration_row):
    """Peaks of |u|, |v|, |a| of the monitored floor at control steps, from rest, no force; the
    outputs stacked as (displacement, velocity, relative, absolute acceleration)."""
    x = recurse(phi, windows @ gamma_g.T)
    ground = np.concatenate([windows[:, 0], windows[-1:, -1]])
    resp = np.einsum("rnj,tj->trn", out_x, x) + out_g[None] * ground[:, None, None]
    m = monitored
    return np.array(
        [np.abs(resp[:, 0, m]).max(), np.abs(resp[:, 1, m]).max(), np.abs(resp[:, acceleration_row, m]).max()]
    )


def _zero_law(n_sensors: int, n_x: int, n_dev: int, d_max: int) -> dict:
    shapes = {"c": (n_sensors, n_x), "d": (n_sensors, n_dev), "gain": (n_x, n_sensors),
              "disturbance_gain": (n_sensors,), "gamma_g1": (n_x,), "phi": (n_x, n_x), "gamma_f": (n_x, n_dev),
              "gamma_w": (n_x,), "feedback": (n_dev, n_x + d_max * n_dev)}
    return {k: np.zeros(shape) for k, shape in shapes.items()}


def _response_params(plant: Plant, motion: GroundMotion, config: EnvConfig, delay_s, response_max, base_gain):
    """The float64 arrays of the paper's face (see :func:`make_params`)."""
    delay = config.delay_steps(delay_s)
    model, windows = _step_model(plant, motion, config, config.ground_interpolation)
    phi, gamma_f = model.phi, model.gamma_f
    out_x, out_f, out_g = output_arrays(plant)
    absolute = config.acceleration == "absolute"
    m, n = plant.monitored, plant.n_floors
    if response_max is None:
        response_max = uncontrolled_peaks(phi, model.gamma_g, windows, out_x, out_g, m, 3 if absolute else 2)
    response_max = np.asarray(response_max, dtype=np.float64)
    if response_max.shape != (3,) or not np.all(np.isfinite(response_max)) or np.any(response_max <= 0):
        raise ValueError(
            f"response_max: need 3 positive peaks (u, v, a); got {response_max.tolist()} "
            "(a ground motion of all zeros gives zero uncontrolled peaks)"
        )
    pga = max(float(np.abs(windows).max()), 1e-12)
    levels = config.levels
    # The largest commandable |force|: the continuous range, or the largest discrete level.
    force_max = float(config.force_max) if config.continuous else float(np.abs(levels).max())
    if config.normalise_observation:
        obs_scale = np.array([response_max[0]] * 3 + [response_max[1], response_max[2], pga])
        force_scale = max(force_max, 1.0)  # the pending commands then lie in [-1, 1]
    else:
        obs_scale, force_scale = np.ones(6), 1.0
    predict_phi, predict_pending = prediction_operators(phi, gamma_f, delay, int(config.d_max_steps))
    base_gain = np.zeros(2 * n) if base_gain is None else np.asarray(base_gain, np.float64)
    if base_gain.shape != (2 * n,) or not np.all(np.isfinite(base_gain)):
        raise ValueError(f"base_gain: needs {2 * n} finite gains (one per state), got {base_gain.tolist()}")
    if np.any(base_gain != 0) and not config.residual:
        raise ValueError("base_gain: only a residual env (env config residual=True) has a base law")
    heights = np.ones(n) if plant.story_heights is None else plant.story_heights
    arrays = dict(
        phi=phi, gamma_f=gamma_f, gamma_g=model.gamma_g, ground_windows=windows, out_x=out_x, out_f=out_f,
        out_g=out_g, drift_u=plant.interstory_drift_matrix(),
        force_levels=levels, force_caps=[force_max], delay=delay, reward_weights=config.reward_weights,
        reward_scale=response_max, force_penalty=config.force_penalty / FORCE_UNITS[config.force_unit],
        penalise_commanded=1.0 if config.penalise == "commanded" else 0.0, story_heights=heights,
        sensor_x=np.zeros((6, 2 * n)), sensor_f=np.zeros((6, 1)), sensor_g=np.zeros(6), sensor_scale=obs_scale,
        noise_rms=0.0, command_scale=force_scale, predict_phi=predict_phi, predict_pending=predict_pending,
        state_scale=np.ones(2 * n), base_gain=base_gain, correction_scale=1.0,
        base=_zero_law(6, 2 * n, 1, int(config.d_max_steps)),
    )
    return arrays, dict(monitored=m, acceleration_row=3 if absolute else 2)


def check_against(plant: Plant, config: BuildingEnvConfig) -> None:
    """Refuse sensor indices outside the plant, naming the field and the value."""
    n = plant.n_floors
    for field in ("accelerometer_floors", "drift_stories"):
        indices = getattr(config, field) or ()
        outside = [i for i in indices if i >= n]
        if outside:
            raise ValueError(f"env.{field}: index {outside[0]} is outside the {n}-story building "
                             f"(0-based 0..{n - 1}), got {indices!r}")


def sensor_matrices(plant: Plant, config: BuildingEnvConfig):
    """``(S_x, S_f, S_g, force_rows)``: readings ``S_x x + S_f f + S_g ag`` in observation order,
    and the rows that are actuator forces (with ``full_state`` and a lag), whose scale is the cap.

    The readings are :func:`~jaxrl_delay.physics.sensors.measurement_matrices`'s (the LQG measures
    the same rows); with a lag the device forces are the last states, so their columns move from
    ``S_f`` into ``S_x`` and the full state also holds them."""
    check_against(plant, config)
    n, n_dev = plant.n_floors, plant.n_devices
    floors = range(n) if config.accelerometer_floors is None else config.accelerometer_floors
    sensors = Sensors(acceleration_floors=() if config.full_state else tuple(floors),
                      drift_stories=() if config.full_state else tuple(config.drift_stories),
                      ground=config.observe_ground, state=config.full_state)
    s_x, s_f, s_g = measurement_matrices(plant, sensors)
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


def _sensor_params(plant: Plant, motion: GroundMotion, config: BuildingEnvConfig, delay_s, base_law, sample_law):
    """The float64 arrays of the benchmark building's face (see :func:`make_params`)."""
    check_against(plant, config)
    delay = config.delay_steps(delay_s)
    lagged = config.actuator_lag_s is not None
    model, windows = _step_model(plant, motion, config, lag=config.actuator_lag_s)
    n, n_dev, d_max = plant.n_floors, plant.n_devices, int(config.d_max_steps)
    out_x, out_f, out_g = output_arrays(plant, lagged)
    x = recurse(model.phi, windows @ model.gamma_g.T)  # the uncontrolled response at t_0 .. t_T
    acceleration, drift = x @ out_x[3].T, x[:, :n] @ plant.interstory_drift_matrix().T
    ground = np.concatenate([windows[:, 0], windows[-1:, -1]])
    heights = np.asarray(plant.story_heights, np.float64)
    worst = np.stack([np.abs(drift / heights).max(axis=1), np.abs(acceleration).max(axis=1)])
    peaks = worst.max(axis=1)
    if not np.all(peaks > 0):
        raise ValueError(f"motion: {motion.name!r} gives no uncontrolled response within the episode "
                         f"(peak drift ratio {peaks[0]}, peak acceleration {peaks[1]} m/s^2), "
                         "so the reward has nothing to normalise by")
    sensor_x, sensor_f, sensor_g, force_rows = sensor_matrices(plant, config)
    readings = np.abs(x @ sensor_x.T + ground[:, None] * sensor_g).max(axis=0)
    caps = np.asarray(plant.force_caps, np.float64)
    # The actuator-force rows (full state with a lag, one per device in order) have no
    # uncontrolled response; their natural scale is the cap.
    readings[force_rows] = caps[: int(force_rows.sum())]
    law = _checked_base_law(base_law, n, n_dev, config, sensor_x.shape[0])
    predict_phi, predict_pending = prediction_operators(law["phi"], law["gamma_f"], delay, d_max)
    state_peaks = np.abs(x[:, :2 * n]).max(axis=0)
    arrays = dict(
        phi=model.phi, gamma_f=model.gamma_f, gamma_g=model.gamma_g, ground_windows=windows,
        out_x=out_x[3:], out_f=out_f[3:], out_g=out_g[3:], drift_u=plant.interstory_drift_matrix(),
        force_levels=[-caps[0], caps[0]], force_caps=caps, delay=delay, reward_weights=config.reward_weights,
        reward_scale=peaks if config.reward_criteria == "peak" else np.mean(worst**2, axis=1),
        force_penalty=config.force_penalty, penalise_commanded=0.0, story_heights=heights,
        sensor_x=sensor_x, sensor_f=sensor_f, sensor_g=sensor_g, sensor_scale=np.where(readings > 0, readings, 1.0),
        noise_rms=config.noise_rms, command_scale=caps if n_dev > 1 else caps[0], predict_phi=predict_phi,
        predict_pending=predict_pending,
        state_scale=np.where(state_peaks > 0, state_peaks, 1.0), base_gain=np.zeros(2 * n),
        correction_scale=config.correction_scale, base=law,
    )
    sample = _checked_sample_law(sample_law, plant, config, model.phi.shape[0])
    return arrays, {} if sample is None else {"sample": sample}


def _checked_base_law(law: dict | None, n: int, n_dev: int, config: BuildingEnvConfig, n_sensors: int) -> dict:
    zeros = _zero_law(n_sensors, 2 * n, n_dev, int(config.d_max_steps))
    needs = config.runs_lqg
    if law is None:
        if needs:
            raise ValueError("base_law: a residual env on the LQG (residual=True) needs its base law, a predicting "
                             "env (observe_predicted=True) its estimator")
        return zeros
    if not needs:
        raise ValueError("base_law: only a residual env on the LQG (residual=True, residual_base='lqg') or a "
                         "predicting env (observe_predicted=True) has a base law")
    for k, zero in zeros.items():
        value = np.asarray(law.get(k), np.float64) if k in law else None
        if value is None or value.shape != zero.shape or not np.all(np.isfinite(value)):
            raise ValueError(f"base_law[{k!r}]: needs a finite array of shape {zero.shape}, got "
                             f"{None if value is None else value.shape}")
    return {k: np.asarray(law[k], np.float64) for k in zeros}


_SAMPLE_KEYS = ("a", "b", "c", "sensor_x", "sensor_f", "sensor_g", "sensor_range", "noise_scale")


def _checked_sample_law(law: dict | None, plant: Plant, config: BuildingEnvConfig, n_x: int) -> dict | None:
    if law is None:
        if config.runs_sample:
            raise ValueError("sample_law: a residual env on the sample controller (residual_base='sample_lqg') needs "
                             "its compensator (sample_law_from_controller)")
        return None
    if not config.runs_sample:
        raise ValueError("sample_law: only a residual env with residual_base='sample_lqg' has a compensator")
    missing = [k for k in _SAMPLE_KEYS if k not in law]
    if missing:
        raise ValueError(f"sample_law: missing {missing}")
    out = {k: np.asarray(law[k], np.float64) for k in _SAMPLE_KEYS}
    n_c, n_r, n_dev = out["a"].shape[0], out["b"].shape[-1], plant.n_devices
    shapes = {"a": (n_c, n_c), "b": (n_c, n_r), "c": (n_dev, n_c), "sensor_x": (n_r, n_x), "sensor_f": (n_r, n_dev),
              "sensor_g": (n_r,), "sensor_range": (), "noise_scale": (n_r,)}
    for k, shape in shapes.items():
        if out[k].shape != shape or not np.all(np.isfinite(out[k])):
            raise ValueError(f"sample_law[{k!r}]: needs a finite array of shape {shape}, got {out[k].shape}")
    return out


def make_params(
    plant: Plant,
    motion: GroundMotion,
    config: EnvConfig | BuildingEnvConfig,
    delay_s: float = 0.0,
    response_max: Sequence[float] | None = None,
    dtype=jnp.float32,
    base_gain: Sequence[float] | None = None,
    base_law: dict | None = None,
    sample_law: dict | None = None,
) -> EnvParams:
    """Validated params of one run: the exact model of ``plant`` under ``motion`` with the commands
    delayed by ``delay_s`` [s] (a whole number of control steps, shorter than the episode, at most
    ``d_max_steps``), in the face ``config`` chooses.

    The reward normalisers and the observation's scales are the peaks of the uncontrolled response
    to ``motion``, computed here; ``response_max`` [m, m/s, m/s^2] overrides the paper face's.
    ``base_gain`` (2n,) [N per m, N per m/s]: the paper face's residual base law (default zero).
    ``base_law``: the building face's LQG, :func:`base_law_from_lqg`'s arrays (float64; required
    with ``config.residual`` on the LQG or ``config.observe_predicted``, whose prediction runs its Kalman
    filter, and refused without them). ``sample_law``: the fixed compensator,
    :func:`sample_law_from_controller`'s arrays (required with ``residual_base = "sample_lqg"``, refused
    otherwise)."""
    if isinstance(config, BuildingEnvConfig):
        if response_max is not None or base_gain is not None:
            raise ValueError("make_params: response_max and base_gain belong to the paper face (EnvConfig); "
                             "the building face normalises by its own peaks and takes base_law")
        arrays, static = _sensor_params(plant, motion, config, delay_s, base_law, sample_law)
    else:
        _one_device(plant)
        if base_law is not None or sample_law is not None:
            raise ValueError("base_law: the paper face (EnvConfig) takes base_gain; base_law and sample_law are "
                             "the building face's")
        arrays, static = _response_params(plant, motion, config, delay_s, response_max, base_gain)
    if plant.n_devices == 1:  # forces are scalars inside a step: their matrices drop the device axis
        for table, keys in ((arrays, ("gamma_f", "out_f", "sensor_f")), (arrays["base"], ("d", "gamma_f"))):
            table.update({k: np.asarray(table[k])[..., 0] for k in keys})
    as_array = lambda v: jnp.asarray(v, dtype)  # noqa: E731
    base = BaseLaw(**{k: as_array(v) for k, v in arrays.pop("base").items()})
    if "sample" in static:
        static["sample"] = SampleLaw(**{k: as_array(v) for k, v in static["sample"].items()})
    delay = jnp.asarray(arrays.pop("delay"), jnp.int32)
    return EnvParams(**{k: as_array(v) for k, v in arrays.items()}, delay=delay, base=base, **static)


def _one_device(plant: Plant) -> None:
    if plant.n_devices != 1:
        raise ValueError(f"env: the paper face (EnvConfig) drives one actuator; {plant.name or 'the plant'} has "
                         f"{plant.n_devices} devices (use BuildingEnvConfig)")


def make_env(plant: Plant, config: EnvConfig | BuildingEnvConfig):
    """The static env for ``plant`` under ``config``: a :class:`Env`, or for the paper face's
    discrete actions its :class:`~jaxrl_delay.envs.discrete.DiscreteForces` adapter."""
    common = dict(n_floors=plant.n_floors, n_devices=plant.n_devices, episode_steps=int(config.episode_steps),
                  d_max_steps=int(config.d_max_steps), observe_pending=config.observe_pending,
                  observe_predicted=config.observe_predicted, residual=config.residual)
    if isinstance(config, BuildingEnvConfig):
        return Env(**common, n_sensors=int(sensor_matrices(plant, config)[0].shape[0]),
                   reward_form=REWARD_CRITERIA[config.reward_criteria],
                   observation_form=SENSORS, estimator=KALMAN, lagged=config.actuator_lag_s is not None,
                   noisy=config.noise_rms > 0, column_sum_max=8, residual_base=config.residual_base)
    _one_device(plant)
    env = Env(**common, n_sensors=6)
    if config.continuous:
        return env
    from .discrete import DiscreteForces

    return DiscreteForces(env, n_actions=len(config.levels))


def clipped_command(action, action_dim: int, caps, env: str):
    """``clip(action, -1, 1) * caps`` [N], refusing an action that is not of shape ``(action_dim,)``
    (``env`` names the env in the message)."""
    action = jnp.asarray(action)
    if action.shape != (action_dim,):
        raise ValueError(f"action: {env} takes a float array of shape ({action_dim},) in "
                         f"[-1, 1], one entry per device, got shape {action.shape} ({action.dtype})")
    return jnp.clip(action.astype(caps.dtype), -1.0, 1.0) * caps


def without_base_law(params: EnvParams) -> EnvParams:
    """``params`` with the base law's feedback zeroed: a zero action then commands zero force, so a
    residual env runs as the uncontrolled plant (an LQG's estimator, or the compensator's state,
    still runs, on nothing it acts on). A plain env's params come back unchanged in value."""
    sample = None if params.sample is None else params.sample.replace(c=jnp.zeros_like(params.sample.c))
    return params.replace(base_gain=jnp.zeros_like(params.base_gain),
                          base=params.base.replace(feedback=jnp.zeros_like(params.base.feedback)), sample=sample)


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


def device_stories(plant: Plant) -> np.ndarray:
    """The 0-based story of each device (n_devices,): a device column must be a story device, +1 at
    floor i and -1 at floor i-1 (+1 alone for story 0)."""
    n = plant.n_floors
    patterns = np.eye(n) - np.eye(n, k=1)  # column i: story i's device pattern
    stories = []
    for j, column in enumerate(np.asarray(plant.devices).T):
        matches = np.flatnonzero(np.all(patterns.T == column, axis=1))
        if matches.size != 1:
            raise ValueError(f"plant.devices: column {j} of {plant.name or 'the plant'} is not a story device "
                             f"(+1 at floor i, -1 at floor i-1)")
        stories.append(int(matches[0]))
    return np.asarray(stories)


def sample_law_from_controller(controller, plant: Plant, motion: GroundMotion, config: BuildingEnvConfig) -> dict:
    """The arrays of :class:`SampleLaw` (float64, SI) from a
    :class:`jaxrl_delay.baselines.sample_lqg.SampleLQG` (volts in, volts out, one command per story)
    for ``plant``: the volt gains folded into its matrices (``b = Bk`` V per m/s^2, ``c = force_per_volt
    Ck`` per device, each device taking its story's command), its accelerometers (``sensor_floors``,
    absolute accelerations, no ground sensor) computed from the plant's state like the env's sensors,
    the A/D range ``full_scale_volts / volts_per_acceleration`` [m/s^2]; no quantisation (its step,
    ``2 full_scale / 2^bits`` V, 0.3 mV for 16 bits, is far below the sensor noise). ``noise_scale``: each
    accelerometer's uncontrolled peak [m/s^2] under ``motion`` (the reference motion), the scale of the
    env's noise rule. The controller runs at the env's step: design it at ``config.control_dt``."""
    stories = device_stories(plant)
    gains = compensator_gains(controller, config.control_dt, stories, plant.name or "the plant", "sample_law")
    floors = tuple(int(f) for f in controller.sensor_floors)
    own = dataclasses.replace(config, accelerometer_floors=floors, drift_stories=(), observe_ground=False,
                              full_state=False)
    sensor_x, sensor_f, sensor_g, _ = sensor_matrices(plant, own)
    model, windows = _step_model(plant, motion, config, lag=config.actuator_lag_s)
    x = recurse(model.phi, windows @ model.gamma_g.T)
    ground = np.concatenate([windows[:, 0], windows[-1:, -1]])
    peaks = np.abs(x @ sensor_x.T + ground[:, None] * sensor_g).max(axis=0)
    return {**gains, "sensor_x": sensor_x, "sensor_f": sensor_f, "sensor_g": sensor_g,
            "noise_scale": np.where(peaks > 0, peaks, 1.0)}


def compensator_gains(controller, control_dt: float, stories, plant_name: str, key: str) -> dict:
    """The sample controller's gains in SI units, for the env that runs it at ``control_dt`` [s] with
    device k in story ``stories[k]``: ``a = Ak``, ``b = Bk`` times the sensors' volts per m/s^2,
    ``c = force_per_volt Ck`` per device (each device taking its story's command) and the A/D range
    ``full_scale_volts / volts_per_acceleration`` [m/s^2] (float64). Refuses, naming ``key``, a
    controller at another step, one with feedthrough, or one designed for another layout."""
    dt = float(getattr(controller, "dt"))
    if abs(dt - control_dt) > 1e-12 * control_dt:
        raise ValueError(f"{key}: the controller samples every {dt} s, the env steps every {control_dt} s")
    if np.any(np.asarray(controller.Dk) != 0):
        raise ValueError(f"{key}: the compensator must have no feedthrough (Dk = 0)")
    stories = np.asarray(stories)
    counts = tuple(int(np.count_nonzero(stories == i)) for i in range(len(controller.devices_per_story)))
    if counts != tuple(controller.devices_per_story) or stories.size != sum(counts):
        raise ValueError(f"{key}: {plant_name} has devices per story {tuple(np.bincount(stories))}, the controller "
                         f"was designed for {tuple(controller.devices_per_story)}")
    gain = float(controller.volts_per_acceleration)
    return {"a": np.asarray(controller.Ak, np.float64), "b": np.asarray(controller.Bk, np.float64) * gain,
            "c": float(controller.force_per_volt) * np.asarray(controller.Ck, np.float64)[stories],
            "sensor_range": float(controller.full_scale_volts) / gain}


def stack_params(params: Sequence[EnvParams]) -> EnvParams:
    """Stack per-run EnvParams along a new leading run axis (for vmap)."""
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *params)
