"""The delayed-actuator structural-control environment, as pure JAX functions.

gymnax-style: an :class:`Env` holds only static facts (shapes); everything physical lives in
an :class:`EnvParams` pytree, so runs with different delays, force penalties or ground motions
are one vmapped program.

One environment step is one control step of ``control_dt`` seconds:

1. the action sets the commanded force [N]: a discrete action (an int32 index) picks it from
   ``force_levels``; a continuous action (``EnvConfig.action = "continuous"``: a float array of
   shape ``(action_dim,)``, one entry per actuator, one actuator today) commands
   ``clip(a, -1, 1) * force_max``;
2. the command enters the delay line; the force applied over this step is the one commanded
   ``delay`` steps ago (zero before any command has arrived);
3. the structure advances exactly (matrix exponential) with that force held and the ground
   acceleration linear (or held) between the record samples inside the step;
4. the reward is computed from the monitored floor's response at the end of the step.

Conventions: SI units; displacement is relative to the ground; a positive force acts in the
positive displacement direction; the acceleration reported at the end of a step uses the
force that acted during that step (its left limit). Episodes end only by the time limit
(``truncated``), never by ``terminated``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from ..physics.ground_motion import GroundMotion, resample
from ..physics.simulation import recurse
from ..physics.structure import Structure, discretise
from . import delay as delay_line

FORCE_UNITS = {"N": 1.0, "kN": 1e3}
N_ACTUATORS = 1  # the structure's actuator is one force pattern; a continuous action has one entry per actuator


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Host-side environment settings. Defaults follow the paper where it is explicit.

    control_dt [s]: the sensor/control interval (paper: 100 Hz). episode_steps: control steps
    per episode (paper: 6000, i.e. 60 s; the record is padded with zeros, i.e. free
    vibration, or trimmed). d_max_steps: the longest delay the program can hold (static).
    action: ``"discrete"`` (an action is an index into the force levels) or ``"continuous"`` (an
    action is a float array of shape ``(action_dim,)`` in [-1, 1], one entry per actuator, and
    commands ``clip(a, -1, 1) * force_max``; ``n_actions`` and ``force_levels`` are then ignored).
    force_max [N] and n_actions: evenly spaced force levels in [-force_max, force_max], unless
    ``force_levels`` [N] lists them. reward_weights: weights of the displacement, velocity
    and acceleration terms. force_penalty per ``force_unit`` of |force| (see README: the
    paper's 0.005 per N outweighs the whole response reward at 600 N, so the default is per
    kN). penalise: ``"applied"`` (the force acting on the structure, the paper's
    "actuation force at time t") or ``"commanded"``. acceleration: ``"absolute"`` or
    ``"relative"`` acceleration in the state and reward. ground_interpolation: ``"linear"``
    or ``"hold"`` between record samples. observe_pending: append the commands in flight
    (padded to d_max_steps, zero beyond the delay) to the observation. observe_predicted: append
    the monitored floor's displacement and velocity predicted for the step at which the command
    issued now first acts, from the current state and the commands in flight, without ground
    motion (the Smith predictor's state: two numbers that summarise the d_max forces in flight
    for the dynamics). normalise_observation:
    divide the observation by the uncontrolled peaks (the paper does not say; raw SI values
    are ~1e-2 and train poorly). residual (continuous only): an action is a correction to a base
    state-feedback law on the predicted state, the env commanding
    ``clip(clip(a, -1, 1) force_max - K x_pred, -force_max, force_max)`` with the gain K
    (``EnvParams.base_gain`` [N per unit of state], zero unless set: residual policy learning,
    Silver et al. 2018; Johannink et al. 2019).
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
        def bad(field, value, why):
            raise ValueError(f"env.{field}: {why}, got {value!r}")

        if not (math.isfinite(self.control_dt) and self.control_dt > 0):
            bad("control_dt", self.control_dt, "must be positive")
        if int(self.episode_steps) != self.episode_steps or self.episode_steps < 1:
            bad("episode_steps", self.episode_steps, "must be a positive whole number")
        if int(self.d_max_steps) != self.d_max_steps or self.d_max_steps < 0:
            bad("d_max_steps", self.d_max_steps, "must be a non-negative whole number")
        if self.action not in ("discrete", "continuous"):
            bad("action", self.action, "must be 'discrete' or 'continuous'")
        if self.continuous and not (math.isfinite(self.force_max) and self.force_max >= 0):
            bad("force_max", self.force_max, "must be non-negative")  # the continuous range, even with force_levels
        if self.force_levels is not None:
            if len(self.force_levels) == 0:
                bad("force_levels", self.force_levels, "must list at least one force")
            if not all(math.isfinite(f) for f in self.force_levels):
                bad("force_levels", self.force_levels, "must be finite")
        else:
            if self.n_actions < 1:
                bad("n_actions", self.n_actions, "must be at least 1")
            if not (math.isfinite(self.force_max) and self.force_max >= 0):
                bad("force_max", self.force_max, "must be non-negative")
        if len(self.reward_weights) != 3:
            bad("reward_weights", self.reward_weights, "needs 3 weights (displacement, velocity, acceleration)")
        if not (math.isfinite(self.force_penalty) and self.force_penalty >= 0):
            bad("force_penalty", self.force_penalty, "must be non-negative (it is a penalty)")
        if self.force_unit not in FORCE_UNITS:
            bad("force_unit", self.force_unit, f"must be one of {sorted(FORCE_UNITS)}")
        if self.penalise not in ("applied", "commanded"):
            bad("penalise", self.penalise, "must be 'applied' or 'commanded'")
        if self.acceleration not in ("absolute", "relative"):
            bad("acceleration", self.acceleration, "must be 'absolute' or 'relative'")
        if self.ground_interpolation not in ("linear", "hold"):
            bad("ground_interpolation", self.ground_interpolation, "must be 'linear' or 'hold'")
        if self.residual and not self.continuous:
            bad("action", self.action, "a residual action corrects a continuous force: needs 'continuous'")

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

    def delay_steps(self, delay_s: float) -> int:
        """Convert a delay [s] to whole control steps, refusing impossible values."""
        delay_s = float(delay_s)
        steps = delay_s / self.control_dt
        if not math.isfinite(delay_s) or delay_s < 0:
            raise ValueError(f"delay: must be non-negative, got {delay_s!r} s")
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise ValueError(
                f"delay: {delay_s!r} s is not a whole number of control steps of {self.control_dt} s"
            )
        steps = int(round(steps))
        if steps >= self.episode_steps:
            raise ValueError(
                f"delay: {delay_s!r} s ({steps} steps) is not shorter than the episode "
                f"({self.episode_steps} steps = {self.episode_steps * self.control_dt:g} s)"
            )
        if steps > self.d_max_steps:
            raise ValueError(
                f"delay: {delay_s!r} s ({steps} steps) exceeds env.d_max_steps = {self.d_max_steps}"
            )
        return steps


@struct.dataclass
class EnvParams:
    """Everything physical about one environment, as arrays (a pytree; vmappable).

    The structure advances over one control step as
    ``x' = phi x + gamma_f f + gamma_g @ ground_windows[t]`` where ``ground_windows[t]`` holds
    the record samples [m/s^2] inside control step t (both ends included).
    """

    phi: jnp.ndarray  # (2n, 2n)
    gamma_f: jnp.ndarray  # (2n,) per N
    gamma_g: jnp.ndarray  # (2n, S+1) per m/s^2
    ground_windows: jnp.ndarray  # (T, S+1) m/s^2
    out_x: jnp.ndarray  # (4, n, 2n): displacement, velocity, rel. acc., abs. acc. from x
    out_f: jnp.ndarray  # (4, n) from the applied force
    out_g: jnp.ndarray  # (4, n) from the ground acceleration
    force_levels: jnp.ndarray  # (A,) N; continuous env: [-force_max, force_max] (its range, not actions)
    force_max: jnp.ndarray  # N: a continuous action a commands clip(a, -1, 1) * force_max; discrete: max |level|
    delay: jnp.ndarray  # int32, control steps
    response_max: jnp.ndarray  # (3,) uncontrolled peaks of u [m], v [m/s], a [m/s^2] (monitored floor)
    obs_scale: jnp.ndarray  # (6,) divisors for (u, u-1, u-2, v, a, ag)
    force_scale: jnp.ndarray  # N, divisor for the pending commands in the observation
    reward_weights: jnp.ndarray  # (3,)
    force_penalty_per_newton: jnp.ndarray  # reward lost per N of |force|
    penalise_commanded: jnp.ndarray  # 1.0: penalise the command; 0.0: the applied force
    predict_phi: jnp.ndarray  # (2n, 2n) phi^delay: the state `delay` steps ahead, unforced
    predict_pending: jnp.ndarray  # (d_max, 2n) row j: phi^(delay-1-j) gamma_f for j < delay, else 0 (per N)
    base_gain: jnp.ndarray  # (2n,) N per unit of state: a residual env's base law -K x_pred (zero: none)
    monitored: int = struct.field(pytree_node=False, default=0)
    acceleration_row: int = struct.field(pytree_node=False, default=3)


@struct.dataclass
class EnvState:
    x: jnp.ndarray  # (2n,) [u, u'] of every floor
    u_prev: jnp.ndarray  # (2,) monitored displacement one and two steps ago [m]
    force_applied: jnp.ndarray  # N, the force that acted during the last step
    line: delay_line.DelayLine
    t: jnp.ndarray  # int32 control step


@dataclasses.dataclass(frozen=True)
class Env:
    """Static facts about the environment: shapes only, hashable, safe as a jit static."""

    n_dof: int
    episode_steps: int
    d_max_steps: int
    n_actions: int  # discrete actions; a continuous env keeps len(force_levels) = 2 here, unused
    observe_pending: bool = False
    observe_predicted: bool = False
    continuous: bool = False
    residual: bool = False  # the action corrects the base law -base_gain @ predicted state (continuous)

    @property
    def action_dim(self) -> int:
        """Entries of a continuous action, one per actuator (the structure has one); 0 if discrete
        (see :func:`jaxrl_delay.envs.contract.action_dim_of`)."""
        return N_ACTUATORS if self.continuous else 0

    @property
    def observation_size(self) -> int:
        return 6 + (self.d_max_steps if self.observe_pending else 0) + (2 if self.observe_predicted else 0)

    @property
    def delay_free_size(self) -> int:
        """The observation's leading entries that hold the structure's own state, without the
        commands in flight (the optional hook of :class:`jaxrl_delay.envs.contract.HasDelayFreeState`)."""
        return 6

    def delay_of(self, params: EnvParams):
        """The run's delay [control steps] (traced)."""
        return params.delay

    @property
    def command_window(self) -> tuple[int, int] | None:
        """``(offset, width)`` of the commands in flight in the observation (``observe_pending``),
        else None: the optional hook of :class:`jaxrl_delay.envs.contract.HasCommandWindow`.
        None for a continuous env: the window is rebuilt as ``values[action]``, a lookup that a
        float action has no index for, so the replay stores whole observations instead."""
        return (6, self.d_max_steps) if self.observe_pending and not self.continuous else None

    def command_values(self, params: EnvParams):
        """``(delay, values)``: the window's entry j is ``values[a_(t - delay + j)]`` (see
        :class:`jaxrl_delay.learn.replay.CommandWindow`), the commanded force over its scale."""
        return params.delay, params.force_levels / params.force_scale

    def reset(self, key, params: EnvParams):
        del key  # the episode is deterministic given params
        n2 = 2 * self.n_dof
        state = EnvState(
            x=jnp.zeros((n2,), params.phi.dtype),
            u_prev=jnp.zeros((2,), params.phi.dtype),
            force_applied=jnp.zeros((), params.phi.dtype),
            line=delay_line.init(self.d_max_steps, params.phi.dtype),
            t=jnp.zeros((), jnp.int32),
        )
        return self.observation(state, params), state

    def responses(self, state: EnvState, params: EnvParams, ground_now):
        """(4, n) array: displacement, velocity, relative and absolute acceleration."""
        return (
            _matvec(params.out_x, state.x)
            + params.out_f * state.force_applied
            + params.out_g * ground_now
        )

    def _ground_now(self, state: EnvState, params: EnvParams):
        # The sample at the start of step t; at the episode's end, the last window's far end.
        t = jnp.minimum(state.t, self.episode_steps - 1)
        row = params.ground_windows[t]
        return jnp.where(state.t < self.episode_steps, row[0], row[-1])

    def observation(self, state: EnvState, params: EnvParams):
        ground = self._ground_now(state, params)
        resp = self.responses(state, params, ground)
        return self._observe(resp, state.u_prev, ground, state.line, state.x, params)

    def predicted_state(self, x, line, params: EnvParams):
        """The state (2n,) at the step where a command issued now first acts, if the ground stood
        still from now on: ``phi^d x + sum_j phi^(d-1-j) gamma_f f_j`` over the forces in flight."""
        return _matvec(params.predict_phi, x) + delay_line.pending(line, params.delay) @ params.predict_pending

    def predicted_response(self, x, line, params: EnvParams):
        """Monitored-floor (u [m], v [m/s]) of :meth:`predicted_state`."""
        x_ahead = self.predicted_state(x, line, params)
        m = params.monitored
        return jnp.stack([_matvec(params.out_x[0, m], x_ahead), _matvec(params.out_x[1, m], x_ahead)])

    def _observe(self, resp, u_prev, ground, line, x, params: EnvParams):
        m = params.monitored
        base = jnp.stack(
            [resp[0, m], u_prev[0], u_prev[1], resp[1, m], resp[params.acceleration_row, m], ground]
        ) / params.obs_scale
        parts = [base]
        if self.observe_pending:
            parts.append(delay_line.pending(line, params.delay) / params.force_scale)
        if self.observe_predicted:
            parts.append(self.predicted_response(x, line, params) / params.obs_scale[jnp.array([0, 3])])
        return jnp.concatenate(parts) if len(parts) > 1 else base

    def step_metrics(self, info, params: EnvParams) -> dict:
        """Per-step magnitudes whose episode maxima the trainer logs (monitored floor); the
        optional hook of :class:`jaxrl_delay.envs.contract.HasStepMetrics`."""
        m = params.monitored
        return {
            "displacement": jnp.abs(info["displacement"][m]),
            "velocity": jnp.abs(info["velocity"][m]),
            "absolute_acceleration": jnp.abs(info["absolute_acceleration"][m]),
            "relative_acceleration": jnp.abs(info["relative_acceleration"][m]),
            "force": jnp.abs(info["force_applied"]),
        }

    def commanded_force(self, action, params: EnvParams):
        """The force [N] an action commands: ``force_levels[action]`` (discrete), or
        ``clip(action, -1, 1) * force_max`` of the one actuator (continuous; ``action`` of shape
        ``(action_dim,)``). ``self.continuous`` is static, so this is a Python branch."""
        if not self.continuous:
            return params.force_levels[action]
        action = jnp.asarray(action)
        if action.shape != (self.action_dim,):
            raise ValueError(
                f"action: a continuous env takes a float array of shape ({self.action_dim},) in [-1, 1], "
                f"got shape {action.shape} ({action.dtype})"
            )
        forces = jnp.clip(action.astype(params.force_max.dtype), -1.0, 1.0) * params.force_max  # (actuators,) N
        return forces[0]  # gamma_f drives the structure's one actuator

    def base_force(self, state: EnvState, params: EnvParams):
        """A residual env's base force [N], ``-base_gain @ predicted_state``: the law acts on where
        the commands in flight take the structure when the command issued now first acts."""
        return -jnp.dot(params.base_gain, self.predicted_state(state.x, state.line, params))

    def step(self, key, state: EnvState, action, params: EnvParams):
        """Advance one control step. Returns (obs, state, reward, terminated, truncated, info)."""
        del key
        commanded = self.commanded_force(action, params)
        if self.residual:  # static: a plain env's program is unchanged
            commanded = jnp.clip(commanded + self.base_force(state, params), -params.force_max, params.force_max)
        line = delay_line.push(state.line, commanded)
        applied = delay_line.read(line, params.delay)
        t = jnp.minimum(state.t, self.episode_steps - 1)
        window = params.ground_windows[t]
        x = _matvec(params.phi, state.x) + params.gamma_f * applied + _matvec(params.gamma_g, window)
        m = params.monitored
        new_state = EnvState(
            x=x,
            u_prev=jnp.stack([state.x[m], state.u_prev[0]]),
            force_applied=applied,
            line=line,
            t=state.t + 1,
        )
        resp = self.responses(new_state, params, window[-1])
        u, v, a = resp[0, m], resp[1, m], resp[params.acceleration_row, m]
        closeness = 1.0 - jnp.abs(jnp.stack([u, v, a])) / params.response_max
        penalised = jnp.where(params.penalise_commanded > 0, jnp.abs(commanded), jnp.abs(applied))
        reward = _matvec(params.reward_weights, closeness) - params.force_penalty_per_newton * penalised
        truncated = new_state.t >= self.episode_steps
        info = {
            "displacement": resp[0],
            "velocity": resp[1],
            "relative_acceleration": resp[2],
            "absolute_acceleration": resp[3],
            "force_applied": applied,
            "force_commanded": commanded,
            "ground_acceleration": window[-1],
        }
        # The step's own responses are the next observation's (ground_windows[t+1][0] == window[-1]).
        obs = self._observe(resp, new_state.u_prev, window[-1], line, x, params)
        return obs, new_state, reward, jnp.zeros((), bool), truncated, info


def _matvec(a, x):
    """``a @ x`` over the last axis, written as a sum of columns: XLA:CPU runs these tiny
    products as fused elementwise code, measured 1.3-1.6x faster than a dot (benchmarks/)."""
    total = a[..., 0] * x[0]
    for j in range(1, x.shape[0]):
        total = total + a[..., j] * x[j]
    return total


def control_model(structure: Structure, record_dt: float, control_dt: float, interpolation: str):
    """Exact map over one control step made of S record sub-steps.

    Returns (substeps S, phi, gamma_f, gamma_g) with gamma_g of shape (2n, S+1): the weight of
    each record sample inside the control step. All in float64.
    """
    ratio = control_dt / record_dt
    substeps = max(1, int(round(ratio)))
    if abs(ratio - substeps) > 1e-9 * ratio:
        substeps = int(math.ceil(ratio))
    sub = discretise(structure, control_dt / substeps, interpolation)
    n2 = sub.phi.shape[0]
    phi = np.eye(n2)
    gamma_f = np.zeros(n2)
    gamma_g = np.zeros((n2, substeps + 1))
    for i in range(substeps):
        gamma_f = sub.phi @ gamma_f + sub.gamma_f
        gamma_g = sub.phi @ gamma_g
        gamma_g[:, i] += sub.gamma_g0
        gamma_g[:, i + 1] += sub.gamma_g1
        phi = sub.phi @ phi
    return substeps, phi, gamma_f, gamma_g


def ground_windows(motion: GroundMotion, control_dt: float, substeps: int, episode_steps: int) -> np.ndarray:
    """(T, S+1) record samples per control step, resampled to control_dt/S and zero-padded."""
    dt = control_dt / substeps
    if abs(motion.dt - dt) > 1e-12 * dt:
        motion = resample(motion, dt)
    need = episode_steps * substeps + 1
    samples = np.zeros(need)
    k = min(need, motion.n_samples)
    samples[:k] = motion.acceleration[:k]
    idx = np.arange(episode_steps)[:, None] * substeps + np.arange(substeps + 1)[None, :]
    return samples[idx]


def uncontrolled_peaks(phi, gamma_g, windows, out_x, out_g, monitored, acceleration_row):
    """Peaks of |u|, |v|, |a| of the monitored floor at control steps, from rest, no force."""
    x = recurse(phi, windows @ gamma_g.T)
    ground = np.concatenate([windows[:, 0], windows[-1:, -1]])
    resp = np.einsum("rnj,tj->trn", out_x, x) + out_g[None] * ground[:, None, None]
    m = monitored
    return np.array(
        [np.abs(resp[:, 0, m]).max(), np.abs(resp[:, 1, m]).max(), np.abs(resp[:, acceleration_row, m]).max()]
    )


def prediction_operators(phi, gamma_f, delay: int, d_max: int):
    """Host float64 (phi^delay, G) with G[j] = phi^(delay-1-j) gamma_f for j < delay, else 0.

    The state ``delay`` steps ahead is ``phi^delay x + pending @ G`` plus the ground's part,
    where ``pending[j]`` [N] acts during the (j+1)-th step from now.
    """
    phi = np.asarray(phi, np.float64)
    gamma_f = np.asarray(gamma_f, np.float64)
    g = np.zeros((d_max, phi.shape[0]))
    p = np.eye(phi.shape[0])  # phi^k, k = 0 .. delay-1
    for k in range(delay):
        g[delay - 1 - k] = p @ gamma_f
        p = phi @ p
    return p, g


def make_params(
    structure: Structure,
    motion: GroundMotion,
    config: EnvConfig,
    delay_s: float = 0.0,
    response_max: Sequence[float] | None = None,
    dtype=jnp.float32,
    base_gain: Sequence[float] | None = None,
) -> EnvParams:
    """Build validated EnvParams on the host.

    ``response_max`` [m, m/s, m/s^2] overrides the reward normalisers; by default they are the
    uncontrolled peaks of the monitored floor under ``motion`` (the paper's u_max, v_max,
    a_max), computed here. ``base_gain`` (2n,) [N per m, N per m/s]: a residual env's base law
    (``config.residual``; default zero).
    """
    delay = config.delay_steps(delay_s)
    substeps, phi, gamma_f, gamma_g = control_model(
        structure, motion.dt, config.control_dt, config.ground_interpolation
    )
    windows = ground_windows(motion, config.control_dt, substeps, config.episode_steps)
    outputs = structure.output_matrices()
    names = ("displacement", "velocity", "relative_acceleration", "absolute_acceleration")
    out_x = np.stack([outputs[k][0] for k in names])
    out_f = np.stack([outputs[k][1] for k in names])
    out_g = np.stack([outputs[k][2] for k in names])
    acc_row = 3 if config.acceleration == "absolute" else 2
    m = structure.monitored
    if response_max is None:
        response_max = uncontrolled_peaks(phi, gamma_g, windows, out_x, out_g, m, acc_row)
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
        obs_scale = np.ones(6)
        force_scale = 1.0
    predict_phi, predict_pending = prediction_operators(phi, gamma_f, delay, int(config.d_max_steps))
    n_states = phi.shape[0]
    base_gain = np.zeros(n_states) if base_gain is None else np.asarray(base_gain, np.float64)
    if base_gain.shape != (n_states,) or not np.all(np.isfinite(base_gain)):
        raise ValueError(f"base_gain: needs {n_states} finite gains (one per state), got {base_gain.tolist()}")
    if np.any(base_gain != 0) and not config.residual:
        raise ValueError("base_gain: only a residual env (env config residual=True) has a base law")
    as_array = lambda v: jnp.asarray(v, dtype)  # noqa: E731
    return EnvParams(
        phi=as_array(phi),
        gamma_f=as_array(gamma_f),
        gamma_g=as_array(gamma_g),
        ground_windows=as_array(windows),
        out_x=as_array(out_x),
        out_f=as_array(out_f),
        out_g=as_array(out_g),
        force_levels=as_array(levels),
        force_max=as_array(force_max),
        delay=jnp.asarray(delay, jnp.int32),
        response_max=as_array(response_max),
        obs_scale=as_array(obs_scale),
        force_scale=as_array(force_scale),
        reward_weights=as_array(config.reward_weights),
        force_penalty_per_newton=as_array(config.force_penalty / FORCE_UNITS[config.force_unit]),
        penalise_commanded=as_array(1.0 if config.penalise == "commanded" else 0.0),
        predict_phi=as_array(predict_phi),
        predict_pending=as_array(predict_pending),
        base_gain=as_array(base_gain),
        monitored=m,
        acceleration_row=acc_row,
    )


def make_env(structure: Structure, config: EnvConfig) -> Env:
    return Env(
        n_dof=structure.n_dof,
        episode_steps=int(config.episode_steps),
        d_max_steps=int(config.d_max_steps),
        n_actions=len(config.levels),
        observe_pending=bool(config.observe_pending),
        observe_predicted=bool(config.observe_predicted),
        continuous=config.continuous,
        residual=bool(config.residual),
    )


def stack_params(params: Sequence[EnvParams]) -> EnvParams:
    """Stack per-run EnvParams along a new leading run axis (for vmap)."""
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *params)
