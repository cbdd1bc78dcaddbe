"""The yielding 20-story benchmark frame under delayed actuation, as pure JAX functions.

The same contract as the linear building face (:mod:`jaxrl_delay.envs.structural`'s
``BuildingEnvConfig``): gymnax-style ``reset(key, params)`` / ``step(key, state, action, params)``
over a :class:`YieldingParams` pytree (vmappable over runs, delays and ground motions), with the
static facts on the :class:`YieldingBuildingEnv` object. Units are SI (m, m/s, m/s^2, N, s).

Plant: :mod:`jaxrl_delay.physics.nonlinear_frame`'s frame (291 DOFs, lumped plasticity at the
ends of 237 members). The frame's arrays are a static fact of the env, closed over by its
programs (so 20 vmapped runs share one effective-stiffness inverse instead of carrying 20 copies);
``frame_id``, a digest of those arrays, tells two envs on different frames apart as jit statics.

One env step is one 0.01 s control step:

1. the action a in [-1, 1]^25 commands ``clip(a, -1, 1) * caps`` [N] per device (the benchmark's
   25 devices, 4, 2, 2, 1, ..., 1 per story, 1000 kN each);
2. the command enters the delay line (:mod:`jaxrl_delay.envs.delay`); the command that acts over
   this step is the one issued ``delay`` steps ago (zero before any has arrived); each story's
   devices sum into its story force, which pushes floor i by +f_i and floor i-1 by -f_i;
3. the frame takes :func:`~jaxrl_delay.physics.nonlinear_frame.control_step`: two 0.005 s
   Newmark steps with the story forces held and the ground at each step's end from the step's
   ground window (``ground_windows[t]`` = the samples at t_k, t_k + 0.005 and t_k + 0.01 s, the
   linear face's convention at two substeps, so the synthetic training draws of
   ``run/episodes.py`` replace them unchanged);
4. reward and observation at the step's end, with the step's force acting (its left limit):
   ``w_drift (1 - max_i |d_i / h_i| / q_drift) + w_acc (1 - max_j |a_j| / q_acc) - penalty sum_k
   |f_k| / cap_k`` over the 20 story drifts d_i and absolute floor accelerations a_j, q the
   uncontrolled peaks of those maxima on the params' motion (the linear face's ``"peak"`` form,
   the per-step J1 and J2); the observation the absolute accelerometers at
   ``accelerometer_floors`` (default floors 4, 8, 12, 16, 20) and optionally the ground, each over
   its uncontrolled peak, with white Gaussian noise of ``noise_rms`` from the step's key, and
   optionally the commands in flight over the caps (``observe_pending``). Episodes end only by the
   time limit (``truncated``).

Residual (``residual=True``): the action corrects a fixed discrete compensator, the benchmark's
sample controller (:class:`Compensator`, :func:`compensator_from_controller`): the command is
``clip(correction_scale * clip(a, -1, 1) * caps + clip(c @ z_k, -caps, caps), -caps, caps)``, and it
enters the delay line like any command. The compensator reads its own accelerometers at ``t_k`` with
the step's force just applied (the right limit: the frame's floor accelerations at ``t_k`` plus the
story forces' load step over the floor masses, the sample controller's closed loop of
:mod:`jaxrl_delay.baselines.nonlinear_sample`), clipped to the A/D range, with the env's noise
rule, and steps ``z_(k+1) = a z_k + b y_k``. A zero correction is that compensator acting alone,
without its 16-bit quantisation.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from ..physics import nonlinear_frame as nf
from ..physics.benchmark_model import BENCHMARK_FORCE_CAP, TWENTY_STORY_DEVICES, TWENTY_STORY_HEIGHTS
from ..physics.ground_motion import GroundMotion
from ..physics.response import ground_windows
from . import delay as delay_line
from .contract import is_whole
from .structural import _Steps, clipped_command, compensator_gains, stack_params  # noqa: F401  (stack_params re-exported)

SUBSTEPS = int(round(nf.OUTPUT_DT / nf.DT))  # Newmark steps per control step (2)
DEFAULT_ACCELEROMETERS = (3, 7, 11, 15, 19)  # 0-based floors: the benchmark's sensors on floors 4, 8, .., 20


def _finite_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) \
        and math.isfinite(float(value))


def _bad(field, value, why):
    raise ValueError(f"env.{field}: {why}, got {value!r}")


@dataclasses.dataclass(frozen=True)
class YieldingEnvConfig(_Steps):  # _Steps: the delay conversion of the linear faces
    """The yielding frame's env (field names as :class:`~jaxrl_delay.envs.structural.BuildingEnvConfig`'s).

    control_dt [s]: fixed at the frame's 0.01 s output step. episode_steps: control steps per
    episode (the record is zero-padded, i.e. free vibration, or trimmed). d_max_steps: the longest
    delay the program holds (static). accelerometer_floors: 0-based floors with absolute
    accelerometers. observe_ground: append the ground acceleration. noise_rms [-]: measurement noise
    relative to each sensor's uncontrolled peak. reward_weights: (w_drift, w_acc). force_penalty:
    reward lost per unit of sum_k |f_k| / cap_k. observe_pending: append the commands in flight
    (d_max_steps x 25, soonest first, zero beyond the delay) over the caps. devices_per_story and
    force_cap [N]: the benchmark's layout and 1000 kN. max_iter: the frame's iteration cap per
    Newmark step.
    """

    control_dt: float = nf.OUTPUT_DT
    episode_steps: int = 2000
    d_max_steps: int = 100
    accelerometer_floors: tuple[int, ...] = DEFAULT_ACCELEROMETERS
    observe_ground: bool = True
    noise_rms: float = 0.0
    reward_weights: tuple[float, float] = (1.0, 1.0)
    force_penalty: float = 0.0
    observe_pending: bool = False
    devices_per_story: tuple[int, ...] = TWENTY_STORY_DEVICES
    force_cap: float = BENCHMARK_FORCE_CAP
    max_iter: int = 60
    residual: bool = False
    correction_scale: float = 1.0

    def __post_init__(self):
        if not (_finite_number(self.control_dt) and abs(self.control_dt - nf.OUTPUT_DT) < 1e-12):
            _bad("control_dt", self.control_dt, f"the yielding frame steps {nf.OUTPUT_DT} s per control step")
        for field, least in (("episode_steps", 1), ("d_max_steps", 0), ("max_iter", 1)):
            value = getattr(self, field)
            if not is_whole(value) or value < least:
                _bad(field, value, f"must be a whole number >= {least}")
        floors = tuple(self.accelerometer_floors)
        if not all(is_whole(i) and 0 <= i < nf.N_FLOORS for i in floors) or len(set(floors)) != len(floors):
            _bad("accelerometer_floors", self.accelerometer_floors,
                 f"must be distinct 0-based floors in 0..{nf.N_FLOORS - 1}")
        object.__setattr__(self, "accelerometer_floors", tuple(int(i) for i in floors))
        for field in ("observe_ground", "observe_pending", "residual"):
            if not isinstance(getattr(self, field), (bool, np.bool_)):
                _bad(field, getattr(self, field), "must be True or False")
            object.__setattr__(self, field, bool(getattr(self, field)))
        if not self.accelerometer_floors and not self.observe_ground:
            _bad("accelerometer_floors", self.accelerometer_floors, "the observation would hold no sensor")
        self._check_noise_and_building_weights()
        if not (_finite_number(self.force_penalty) and self.force_penalty >= 0):
            _bad("force_penalty", self.force_penalty, "must be a number >= 0 (it is a penalty)")
        counts = tuple(self.devices_per_story)
        if len(counts) != nf.N_FLOORS or not all(is_whole(c) and c >= 0 for c in counts) or sum(counts) < 1:
            _bad("devices_per_story", self.devices_per_story,
                 f"needs {nf.N_FLOORS} whole counts >= 0, at least one device")
        object.__setattr__(self, "devices_per_story", tuple(int(c) for c in counts))
        if not (_finite_number(self.force_cap) and self.force_cap > 0):
            _bad("force_cap", self.force_cap, "must be a positive force [N]")
        if not (_finite_number(self.correction_scale) and 0 < self.correction_scale <= 1):
            _bad("correction_scale", self.correction_scale, "must be in (0, 1], a fraction of each cap")
        if self.correction_scale != 1 and not self.residual:
            _bad("correction_scale", self.correction_scale, "scales a residual's correction: set residual, or leave it at 1")

    @property
    def n_devices(self) -> int:
        return sum(self.devices_per_story)


@struct.dataclass
class Compensator:
    """A residual env's fixed discrete compensator on accelerometers of its own (SI units; the
    module docstring): the benchmark's sample controller without its 16-bit quantisation."""

    a: jnp.ndarray  # (n_c, n_c)
    b: jnp.ndarray  # (n_c, n_readings) per m/s^2
    c: jnp.ndarray  # (n_devices, n_c) N per unit of z
    floors: jnp.ndarray  # (n_readings,) int32, 0-based floors of its accelerometers
    sensor_range: jnp.ndarray  # () m/s^2: the A/D converters' saturation
    noise_scale: jnp.ndarray  # (n_readings,) m/s^2: each reading's uncontrolled peak on the params' motion


@struct.dataclass
class YieldingParams:
    """Everything about one run that varies between runs, as arrays (a pytree; vmappable)."""

    ground_windows: jnp.ndarray  # (T, 3) m/s^2: the ground at t_k, t_k + 0.005 s, t_k + 0.01 s of step k
    delay: jnp.ndarray  # int32, control steps
    force_caps: jnp.ndarray  # (n_devices,) N
    story_of_device: jnp.ndarray  # (20, n_devices) 0/1: story i's force is the sum of its devices'
    story_heights: jnp.ndarray  # (20,) m
    reward_weights: jnp.ndarray  # (2,) drift ratio, absolute acceleration
    reward_scale: jnp.ndarray  # (2,) q_drift [-], q_acc [m/s^2]: the uncontrolled peaks on the params' motion
    force_penalty: jnp.ndarray  # per unit of sum |f_k| / cap_k
    sensor_scale: jnp.ndarray  # (n_sensors,) m/s^2: each sensor's uncontrolled peak
    noise_rms: jnp.ndarray  # relative to sensor_scale
    correction_scale: jnp.ndarray  # a residual's correction reach, a fraction of each cap
    compensator: Compensator | None = None  # the fixed law a residual corrects


@struct.dataclass
class YieldingState:
    frame: nf.FrameState  # the frame's displacements, hinges and running peaks
    line: delay_line.DelayLine  # device commands [N], (d_max + 1, n_devices)
    force_applied: jnp.ndarray  # (n_devices,) N acting over the last step
    ground: jnp.ndarray  # () m/s^2 at the state's time
    t: jnp.ndarray  # int32 control step
    compensator: jnp.ndarray  # (n_c,) the compensator's state (residual), else (0,)


def frame_digest(frame: nf.NonlinearFrame) -> str:
    """A short digest of the frame's arrays: envs on different frames are different jit statics."""
    h = hashlib.sha256()
    for leaf in jax.tree.leaves(frame):
        array = np.asarray(leaf)
        h.update(str((array.shape, array.dtype)).encode())
        h.update(array.tobytes())
    return h.hexdigest()[:16]


@dataclasses.dataclass(frozen=True)
class YieldingBuildingEnv:
    """Static facts of the yielding env (hashable: ``frame`` is left out of eq/hash, ``frame_id`` in)."""

    n_devices: int
    episode_steps: int
    d_max_steps: int
    accelerometer_floors: tuple[int, ...]
    observe_ground: bool
    observe_pending: bool
    noisy: bool
    max_iter: int
    frame_id: str
    residual: bool
    frame: nf.NonlinearFrame = dataclasses.field(compare=False, hash=False, repr=False)

    n_floors = nf.N_FLOORS
    continuous = True

    @property
    def action_dim(self) -> int:
        """One action entry per device."""
        return self.n_devices

    @property
    def n_sensors(self) -> int:
        return len(self.accelerometer_floors) + int(self.observe_ground)

    @property
    def observation_size(self) -> int:
        return self.n_sensors + (self.d_max_steps * self.n_devices if self.observe_pending else 0)

    @property
    def delay_free_size(self) -> int:
        """The leading observation entries that hold the sensors, before the commands in flight."""
        return self.n_sensors

    def delay_of(self, params: YieldingParams):
        """The run's delay [control steps] (traced)."""
        return params.delay

    def commanded_force(self, action, params: YieldingParams):
        """``clip(action, -1, 1) * caps`` [N] for an action of shape ``(n_devices,)``."""
        return clipped_command(action, self.action_dim, params.force_caps, "the yielding env")

    def _dtype(self):
        return self.frame.mass.dtype

    def reset(self, key, params: YieldingParams):
        dtype = self._dtype()
        ground0 = params.ground_windows[0, 0].astype(dtype)
        zeros = jnp.zeros((self.n_devices,), dtype)
        memory = jnp.zeros((params.compensator.a.shape[0] if self.residual else 0,), dtype)
        state = YieldingState(frame=nf.initial_state(self.frame, ground0),
                              line=delay_line.full(self.d_max_steps, zeros), force_applied=zeros,
                              ground=ground0, t=jnp.zeros((), jnp.int32), compensator=memory)
        return self.observation(key, state, params), state

    def absolute_acceleration(self, state: YieldingState):
        """(20,) absolute floor accelerations [m/s^2] at the state (with the last step's force acting)."""
        return state.frame.a[self.frame.floors] + state.ground

    def observation(self, key, state: YieldingState, params: YieldingParams):
        """The observation of ``state`` (what :meth:`step` returns with it), noise from ``key``."""
        acceleration = self.absolute_acceleration(state)
        parts = [acceleration[jnp.asarray(self.accelerometer_floors, jnp.int32)]] if self.accelerometer_floors else []
        if self.observe_ground:
            parts.append(state.ground[None])
        readings = jnp.concatenate(parts) / params.sensor_scale
        if self.noisy:
            readings = readings + params.noise_rms * jax.random.normal(key, readings.shape, readings.dtype)
        if not self.observe_pending:
            return readings
        pending = delay_line.pending(state.line, params.delay) / params.force_caps
        return jnp.concatenate([readings, pending.reshape(-1)])

    def base_command(self, state: YieldingState, params: YieldingParams):
        """The compensator's command [N] at ``state`` (its state alone, clipped to the caps)."""
        return jnp.clip(params.compensator.c @ state.compensator, -params.force_caps, params.force_caps)

    def step(self, key, state: YieldingState, action, params: YieldingParams):
        """Advance one control step. Returns (obs, state, reward, terminated, truncated, info)."""
        commanded = self.commanded_force(action, params)
        if self.residual:  # static: a plain env's program is unchanged
            commanded = jnp.clip(params.correction_scale * commanded + self.base_command(state, params),
                                 -params.force_caps, params.force_caps)
        return self.step_command(key, state, commanded, params)

    def _compensator_step(self, key, state: YieldingState, story_force, params: YieldingParams):
        """The compensator's next state: its accelerometers at the step's start with ``story_force``
        [N] just applied (module docstring), noise from a stream of ``key`` apart from the observation's."""
        law = params.compensator
        before = nf.floor_loads(params.story_of_device @ state.force_applied)
        jump = (nf.floor_loads(story_force) - before) / self.frame.floor_mass
        reading = (self.absolute_acceleration(state) + jump)[law.floors]
        if self.noisy:
            noise = jax.random.normal(jax.random.fold_in(key, 1), reading.shape, reading.dtype)
            reading = reading + params.noise_rms * law.noise_scale * noise
        reading = jnp.clip(reading, -law.sensor_range, law.sensor_range)
        return law.a @ state.compensator + law.b @ reading

    def step_command(self, key, state: YieldingState, commanded, params: YieldingParams):
        """:meth:`step` with the device commands [N] (n_devices,) given."""
        dtype = self._dtype()
        commanded = jnp.reshape(commanded, (self.n_devices,)).astype(dtype)
        line = delay_line.push(state.line, commanded)
        applied = delay_line.read(line, params.delay)
        story_force = params.story_of_device @ applied
        window = params.ground_windows[jnp.minimum(state.t, self.episode_steps - 1)].astype(dtype)
        memory = self._compensator_step(key, state, story_force, params) if self.residual else state.compensator
        frame_state, out = nf.control_step(self.frame, state.frame, window[1:], story_force, max_iter=self.max_iter)
        new_state = YieldingState(frame=frame_state, line=line, force_applied=applied, ground=window[-1],
                                  t=state.t + 1, compensator=memory)
        drift = out.displacement - jnp.concatenate([jnp.zeros((1,), dtype), out.displacement[:-1]])
        acceleration = out.acceleration
        worst = jnp.stack([jnp.max(jnp.abs(drift) / params.story_heights), jnp.max(jnp.abs(acceleration))])
        usage = jnp.sum(jnp.abs(applied) / params.force_caps)
        reward = jnp.sum(params.reward_weights * (1.0 - worst / params.reward_scale)) - params.force_penalty * usage
        hinged = self.frame.hinged[:, None]
        ductility = jnp.max(jnp.where(hinged, jnp.abs(frame_state.phi) / self.frame.yield_curvature[:, None], 0.0))
        info = {"displacement": out.displacement, "velocity": out.velocity, "absolute_acceleration": acceleration,
                "drift": drift, "force_applied": applied, "force_commanded": commanded, "story_force": story_force,
                "ground_acceleration": window[-1], "ductility": ductility, "iterations": out.iterations,
                "step_output": out}
        obs = self.observation(key, new_state, params)
        truncated = new_state.t >= self.episode_steps
        return obs, new_state, reward, jnp.zeros((), bool), truncated, info

    def step_metrics(self, info, params: YieldingParams) -> dict:
        """Per-step magnitudes whose episode maxima the trainer logs: the worst story drift ratio [-],
        the worst absolute floor acceleration [m/s^2], the largest device force [N] (the linear
        building face's names) and the largest member-end ductility |phi| / phi_y [-] (> 1: yielding)."""
        return {
            "drift_ratio": jnp.max(jnp.abs(info["drift"]) / params.story_heights),
            "absolute_acceleration": jnp.max(jnp.abs(info["absolute_acceleration"])),
            "force": jnp.max(jnp.abs(info["force_applied"])),
            "ductility": info["ductility"],
        }


def make_env(frame: nf.NonlinearFrame, config: YieldingEnvConfig) -> YieldingBuildingEnv:
    """The static env on ``frame`` (:func:`~jaxrl_delay.physics.nonlinear_frame.benchmark_frame`;
    float32 for training, float64 for checks) under ``config``."""
    if abs(float(frame.dt) * SUBSTEPS - config.control_dt) > 1e-9:
        raise ValueError(f"frame: steps {float(frame.dt)} s; the env needs {SUBSTEPS} Newmark steps per "
                         f"{config.control_dt} s control step (dt = {config.control_dt / SUBSTEPS} s)")
    return YieldingBuildingEnv(
        n_devices=config.n_devices, episode_steps=int(config.episode_steps), d_max_steps=int(config.d_max_steps),
        accelerometer_floors=config.accelerometer_floors, observe_ground=config.observe_ground,
        observe_pending=config.observe_pending, noisy=config.noise_rms > 0, max_iter=int(config.max_iter),
        frame_id=frame_digest(frame), residual=config.residual, frame=frame)


def story_matrix(devices_per_story) -> np.ndarray:
    """(20, n_devices) 0/1: device k belongs to story i (devices in story order)."""
    stories = np.repeat(np.arange(len(devices_per_story)), devices_per_story)
    return (np.arange(len(devices_per_story))[:, None] == stories[None, :]).astype(np.float64)


def windows_for(motion: GroundMotion, config: YieldingEnvConfig) -> np.ndarray:
    """(episode_steps, 3) ground windows [m/s^2] of ``motion`` at the frame's 0.005 s, zero-padded
    (:func:`jaxrl_delay.physics.response.ground_windows`, the linear face's convention)."""
    return ground_windows(motion, config.control_dt, SUBSTEPS, int(config.episode_steps))


def ground_history(windows) -> np.ndarray:
    """The (T * 2 + 1,) ground history at 0.005 s from t = 0 of (T, 3) windows (``simulate``'s input)."""
    windows = np.asarray(windows)
    return np.concatenate([windows[:, :-1].reshape(-1), windows[-1:, -1]])


def uncontrolled_peaks(frame: nf.NonlinearFrame, windows, config: YieldingEnvConfig, extra_floors=()) -> dict:
    """The uncontrolled frame's peaks on ``windows`` (open loop, no force): ``drift_ratio`` [-],
    ``acceleration`` [m/s^2] (over every floor and output step, t = 0 included), ``sensors``
    (n_sensors,) [m/s^2], each observed sensor's, and ``compensator`` the absolute acceleration
    peaks of ``extra_floors`` (0-based) [m/s^2]."""
    response = nf.simulate(frame, jnp.asarray(ground_history(windows), frame.mass.dtype), max_iter=config.max_iter)
    acceleration = np.asarray(response.acceleration, np.float64)
    drift = np.asarray(response.drift, np.float64)
    heights = np.asarray(TWENTY_STORY_HEIGHTS, np.float64)
    ground = np.concatenate([np.asarray(windows)[:, 0], np.asarray(windows)[-1:, -1]])
    sensors = [np.abs(acceleration[:, list(config.accelerometer_floors)]).max(axis=0)] \
        if config.accelerometer_floors else []
    if config.observe_ground:
        sensors.append(np.abs(ground).max(keepdims=True))
    return {"drift_ratio": float(np.abs(drift / heights).max()), "acceleration": float(np.abs(acceleration).max()),
            "sensors": np.concatenate(sensors),
            "compensator": np.abs(acceleration[:, list(extra_floors)]).max(axis=0) if extra_floors else np.zeros(0)}


def make_params(frame: nf.NonlinearFrame, motion: GroundMotion, config: YieldingEnvConfig,
                delay_s: float = 0.0, compensator: dict | None = None) -> YieldingParams:
    """Validated params of one run on ``frame`` under ``motion`` (zero-padded or trimmed to the
    episode) with the commands delayed by ``delay_s`` [s]. The reward normalisers and the sensors'
    scales are the peaks of the uncontrolled yielding frame on ``motion``, run here once (in the
    frame's dtype). ``compensator``: :func:`compensator_from_controller`'s arrays, required in a
    residual env and refused elsewhere (its noise scales are set here, from the same run). Arrays
    take the frame's dtype."""
    delay = config.delay_steps(delay_s)
    if config.residual != (compensator is not None):
        raise ValueError("compensator: a residual env (residual=True) needs its compensator "
                         "(compensator_from_controller), and only a residual env takes one")
    windows = windows_for(motion, config)
    floors = tuple(int(f) for f in compensator["floors"]) if compensator is not None else ()
    peaks = uncontrolled_peaks(frame, windows, config, floors)
    if not (peaks["drift_ratio"] > 0 and peaks["acceleration"] > 0):
        raise ValueError(f"motion: {motion.name!r} gives no uncontrolled response within the episode, so the "
                         "reward has nothing to normalise by")
    sensors = peaks["sensors"]
    dtype = frame.mass.dtype
    f = lambda v: jnp.asarray(v, dtype)  # noqa: E731
    return YieldingParams(
        ground_windows=f(windows), delay=jnp.asarray(delay, jnp.int32),
        force_caps=f(np.full(config.n_devices, config.force_cap)), story_of_device=f(story_matrix(
            config.devices_per_story)), story_heights=f(TWENTY_STORY_HEIGHTS), reward_weights=f(config.reward_weights),
        reward_scale=f([peaks["drift_ratio"], peaks["acceleration"]]), force_penalty=f(config.force_penalty),
        sensor_scale=f(np.where(sensors > 0, sensors, 1.0)), noise_rms=f(config.noise_rms),
        correction_scale=f(config.correction_scale), compensator=None if compensator is None else Compensator(
            a=f(compensator["a"]), b=f(compensator["b"]), c=f(compensator["c"]),
            floors=jnp.asarray(floors, jnp.int32), sensor_range=f(compensator["sensor_range"]),
            noise_scale=f(np.where(peaks["compensator"] > 0, peaks["compensator"], 1.0))))


def compensator_from_controller(controller, config: YieldingEnvConfig) -> dict:
    """The arrays of :class:`Compensator` (float64, SI; its ``noise_scale`` is :func:`make_params`')
    from a :class:`jaxrl_delay.baselines.sample_lqg.SampleLQG` (volts in, volts out, one command per
    story) at the env's 0.01 s: the volt gains folded into its matrices (``b = Bk`` V per m/s^2,
    ``c = force_per_volt Ck`` per device, each device taking its story's command), its accelerometers
    (``sensor_floors``), the A/D range ``full_scale_volts / volts_per_acceleration`` [m/s^2]."""
    stories = np.repeat(np.arange(len(config.devices_per_story)), config.devices_per_story)
    gains = compensator_gains(controller, config.control_dt, stories, "the env", "compensator")
    return {**gains, "floors": tuple(int(f) for f in controller.sensor_floors)}


def without_base_law(params: YieldingParams) -> YieldingParams:
    """``params`` with the compensator's output zeroed: a zero correction then commands zero force,
    so a residual env runs as the uncontrolled frame. A plain env's params come back unchanged."""
    if params.compensator is None:
        return params
    return params.replace(compensator=params.compensator.replace(c=jnp.zeros_like(params.compensator.c)))
