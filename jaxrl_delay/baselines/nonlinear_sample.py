"""The benchmark's sample controller on the yielding 20-story frame, closed loop, in JAX.

Units are SI (m, m/s, m/s^2, N, s) except where a name says volts [V].

The benchmark designs its sample controller on a linear model and scores it on the nonlinear
one; so does this module. :func:`sample_controller` is :func:`~jaxrl_delay.baselines.sample_lqg.
design_sample_lqg` on the 10-mode design model of the ``ohtori_20story`` preset (the frame condensed
to its 20 floors, the benchmark's kind of linear design model), and :func:`closed_loop` closes it
around :mod:`jaxrl_delay.physics.nonlinear_frame`'s yielding frame.

The loop's timing is :func:`~jaxrl_delay.baselines.sample_lqg.simulate_sample_lqg`'s, at the
controller's 0.01 s (two Newmark steps of the frame's 0.005 s per control step):

* at ``t_k`` the D/A converts ``C_k x_c[k]`` (no feedthrough ``D_k``: the command uses the
  measurements up to ``t_{k-1}``, a one-sample latency); with ``delay_steps = d`` the devices get
  the output issued at ``t_{k-d}`` (zero before). Each story's devices push ``n_i`` times the
  command in volts times ``force_per_volt`` [N], held over ``[t_k, t_{k+1})`` (the D/A's
  zero-order hold). The converters saturate at +-10 V, which is the 1000 kN cap of one device, and
  quantise to 16 bits (``quantise``).
* the accelerometers on floors 4, 8, 12, 16 and 20 read the absolute accelerations at ``t_k`` with
  the force just applied (the right limit: the frame's acceleration at ``t_k`` plus the floors'
  load step over their masses), in volts (10 V per 9.81 m/s^2), plus ``noise`` [V], converted;
  the controller's state takes them for the next step.
* the frame's recorded response is :func:`~jaxrl_delay.physics.nonlinear_frame.simulate`'s, so
  the recorded story forces replayed open loop through ``simulate`` give the same numbers.

:func:`evaluate_ten_cases` scores the loop on the benchmark's ten cases against the uncontrolled
yielding frame: J1-J6 and J11-J17 by :func:`~jaxrl_delay.physics.criteria.criteria`, J7-J10 by
:func:`~jaxrl_delay.physics.criteria.nonlinear_criteria`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from os import PathLike
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..physics import nonlinear_frame as nf
from ..physics.benchmark_model import (BENCHMARK_CASES, TWENTY_STORY_DEVICES, TWENTY_STORY_FLOOR_MASSES,
                                       TWENTY_STORY_HEIGHTS, TWENTY_STORY_WEIGHT, model_from_plant, read_benchmark_record)
from ..physics.criteria import Response, criteria, nonlinear_criteria
from ..physics.presets import benchmark_building
from .sample_lqg import SampleLQG, design_sample_lqg, jax_converter, modal_design_model, sensor_noise

__all__ = ["ClosedLoopRun", "CaseScore", "sample_controller", "closed_loop", "case_ground", "evaluate_ten_cases",
           "response_for_criteria", "score_frame_run", "sample_runs", "uncontrolled_runs", "ten_case_table"]


class ClosedLoopRun(NamedTuple):
    """:func:`closed_loop`'s result: ``response`` the frame's
    :class:`~jaxrl_delay.physics.nonlinear_frame.FrameResponse` (T = K + 1 rows from t = 0),
    ``story_force`` (K, 20) [N] each story's force over control step k (``simulate``'s
    ``story_forces``), ``command_volts`` (K, 20) the D/A outputs reaching the devices [V],
    ``sensor_volts`` (K, 5) the converted measurements [V]."""

    response: nf.FrameResponse
    story_force: jax.Array
    command_volts: jax.Array
    sensor_volts: jax.Array


@functools.lru_cache(maxsize=4)
def sample_controller(dt: float = 0.01) -> SampleLQG:
    """The sample controller designed on the linear ``ohtori_20story`` preset's 10-mode model."""
    return design_sample_lqg(modal_design_model(model_from_plant(benchmark_building("ohtori_20story"))), dt)


class _Gains(NamedTuple):
    ak: jax.Array
    bk: jax.Array
    ck: jax.Array
    per_volt: jax.Array  # story force per command volt [N/V]
    sensors: jax.Array   # indices of the sensed floors


def _checked_delay(delay_steps) -> int:
    if isinstance(delay_steps, bool) or not float(delay_steps).is_integer() or delay_steps < 0:
        raise ValueError(f"closed_loop: delay_steps must be a whole number of control steps >= 0, "
                         f"got {delay_steps!r}")
    return int(delay_steps)


def _check_controller(controller: SampleLQG, frame_dt: float, per_output: int) -> None:
    if not isinstance(controller, SampleLQG):
        raise TypeError(f"closed_loop: controller must be a SampleLQG, got {type(controller).__name__}")
    if controller.n_commands != nf.N_FLOORS:
        raise ValueError(f"closed_loop: the controller commands {controller.n_commands} stories; the frame has "
                         f"{nf.N_FLOORS}")
    if abs(controller.dt - nf.OUTPUT_DT) > 1e-12:
        raise ValueError(f"closed_loop: the controller's dt must be the frame's output step {nf.OUTPUT_DT} s, "
                         f"got {controller.dt!r}")
    if abs(per_output * frame_dt - nf.OUTPUT_DT) > 1e-9:
        raise ValueError(f"closed_loop: steps_per_output={per_output} times the frame's dt {frame_dt!r} s is not "
                         f"the control step {nf.OUTPUT_DT} s")


def closed_loop(frame: nf.NonlinearFrame, controller: SampleLQG, ground: jax.Array, *, delay_steps: int = 0,
                noise: jax.Array | None = None, quantise: bool = True, steps_per_output: int | None = None,
                max_iter: int = 60) -> ClosedLoopRun:
    """The sample controller closed around the yielding frame, from rest (module docstring).

    Args:
        frame: :func:`~jaxrl_delay.physics.nonlinear_frame.benchmark_frame` (its dtype is the loop's).
        controller: a :class:`SampleLQG` with 20 story commands at 0.01 s (:func:`sample_controller`).
        ground: (S + 1,) ground acceleration [m/s^2] at the frame's step from t = 0
            (:func:`~jaxrl_delay.physics.nonlinear_frame.resample`); S a multiple of the steps per
            control step.
        delay_steps: extra command delay [control steps].
        noise: (K, n_sensors) sensor noise [V] added before the A/D, K = S / steps_per_output
            (:func:`~jaxrl_delay.baselines.sample_lqg.sensor_noise`); ``None``: no noise.
        quantise: 16-bit converters (they saturate at +-10 V either way).
        steps_per_output: Newmark steps per control step (default from ``frame.dt``; pass it when
            ``frame`` is traced).
        max_iter: the frame's iteration cap per step.

    Returns:
        :class:`ClosedLoopRun`. Jit-able and ``jax.vmap``-able over ``ground`` and ``noise``.
    """
    delay = _checked_delay(delay_steps)
    if steps_per_output is None:
        steps_per_output = int(round(nf.OUTPUT_DT / float(frame.dt)))
        _check_controller(controller, float(frame.dt), steps_per_output)
    else:
        _check_controller(controller, nf.OUTPUT_DT / steps_per_output, steps_per_output)
    ground = jnp.asarray(ground)
    if ground.ndim != 1 or (ground.shape[0] - 1) % steps_per_output or ground.shape[0] < steps_per_output + 1:
        raise ValueError(f"closed_loop: ground must be (S + 1,) with S a positive multiple of {steps_per_output} "
                         f"steps, got shape {ground.shape}")
    n_out = (ground.shape[0] - 1) // steps_per_output
    if noise is None:
        noise = jnp.zeros((n_out, controller.n_sensors), frame.mass.dtype)
    noise = jnp.asarray(noise)
    if noise.shape != (n_out, controller.n_sensors):
        raise ValueError(f"closed_loop: noise must be (K, n_sensors) = ({n_out}, {controller.n_sensors}) volts, "
                         f"one row per control step, got shape {noise.shape}")
    dtype = frame.mass.dtype
    gains = _Gains(jnp.asarray(controller.Ak, dtype), jnp.asarray(controller.Bk, dtype),
                   jnp.asarray(controller.Ck, dtype),
                   jnp.asarray(np.asarray(controller.devices_per_story) * controller.force_per_volt, dtype),
                   jnp.asarray(controller.sensor_floors))
    converter = (float(controller.full_scale_volts), float(controller.quantum) if quantise else 0.0,
                 float(controller.volts_per_acceleration))
    return _closed_loop(frame, gains, ground, noise, delay, converter, steps_per_output, max_iter)


@functools.partial(jax.jit, static_argnums=(4, 5, 6, 7))
def _closed_loop(frame, gains, ground, noise, delay, converter, per_output, max_iter):
    dtype = frame.mass.dtype
    full, quantum, volts_per_acc = converter
    ground = jnp.asarray(ground, dtype)
    noise = jnp.asarray(noise, dtype)
    n_out = (ground.shape[0] - 1) // per_output

    convert = jax_converter(full, quantum)

    def step(carry, inputs):
        state, xc, in_flight, loads_before = carry
        ag_now, ag_steps, v_noise = inputs
        v_out = convert(gains.ck @ xc)
        if delay:  # the oldest D/A output arrives; this one joins the queue
            v_out, in_flight = in_flight[0], jnp.concatenate([in_flight[1:], v_out[None]])
        force = gains.per_volt * v_out
        loads = nf.floor_loads(force)
        # The absolute accelerations just after t_k: the load step acts on the floors' masses at once.
        sensed = state.a[frame.floors] + ag_now + (loads - loads_before) / frame.floor_mass
        v_in = convert(volts_per_acc * sensed[gains.sensors] + v_noise)
        xc = gains.ak @ xc + gains.bk @ v_in
        state, out = nf.control_step(frame, state, ag_steps, force, max_iter=max_iter)
        return (state, xc, in_flight, loads), (out, force, v_out, v_in)

    first = nf.initial_state(frame, ground[0])
    init = (first, jnp.zeros(gains.ak.shape[0], dtype), jnp.zeros((delay, nf.N_FLOORS), dtype),
            jnp.zeros(nf.N_FLOORS, dtype))
    inputs = (ground[:-1:per_output], ground[1:].reshape(n_out, per_output), noise)
    (final, *_), (steps, force, v_out, v_in) = jax.lax.scan(step, init, inputs)
    return ClosedLoopRun(nf.response_from(frame, first, ground[0], final, steps), force, v_out, v_in)


# --------------------------------------------------------------------------------------
# The ten cases
# --------------------------------------------------------------------------------------


def case_ground(case, folder: str | PathLike, dt: float = nf.DT) -> np.ndarray:
    """A :data:`BENCHMARK_CASES` case's ground acceleration [m/s^2] at the frame's step ``dt`` [s]
    from 0 to its t_f (the record scaled to the intensity, zero-padded)."""
    record = read_benchmark_record(Path(folder) / case.file)
    return nf.resample(case.intensity * np.asarray(record.acceleration), record.dt, dt, duration=case.t_f)


def response_for_criteria(response: nf.FrameResponse, story_force=None, devices_per_story=None) -> Response:
    """A :class:`~jaxrl_delay.physics.criteria.Response` of one frame run (numpy, float64) at the 0.01 s
    outputs: each device's force at ``t_k`` is its story's force over control step k divided by the
    story's devices (held at t_f); its stroke and stroke rate are the story's drift and drift rate."""
    x = np.asarray(response.displacement, dtype=np.float64)
    v = np.asarray(response.velocity, dtype=np.float64)
    if story_force is None:
        per_device = np.zeros((x.shape[0], 0))
        stroke = rate = per_device
    else:
        counts = np.asarray(devices_per_story)
        story = np.asarray(story_force, dtype=np.float64)
        story = np.concatenate([story, story[-1:]])  # the last command held to t_f
        which = np.repeat(np.arange(counts.size), counts)
        per_device = story[:, which] / counts[which]
        stroke = np.diff(x, axis=1, prepend=0.0)[:, which]
        rate = np.diff(v, axis=1, prepend=0.0)[:, which]
    return Response(displacement=x, velocity=v, absolute_acceleration=np.asarray(response.acceleration, np.float64),
                    device_force=per_device, device_stroke=stroke, device_velocity=rate, dt=nf.OUTPUT_DT)


def _host(tree, j):
    return jax.tree_util.tree_map(lambda a: np.asarray(a[j]), tree)


@dataclasses.dataclass(frozen=True)
class CaseScore:
    """One case's criteria (``criteria``'s J1-J6, J11-J17 and ``nonlinear_criteria``'s J7-J10) and
    its peaks: ``peaks`` for the controlled and ``uncontrolled_peaks`` for the uncontrolled frame
    (``peak_drift_ratio`` [-], ``peak_absolute_acceleration`` [m/s^2], ``peak_base_shear`` [N] of
    the whole building, ``plastic_connections``, ``peak_ductility``, ``energy`` [-])."""

    label: str
    intensity: float
    criteria: dict
    peaks: dict
    uncontrolled_peaks: dict


def _peaks(response: nf.FrameResponse) -> dict:
    heights = np.asarray(TWENTY_STORY_HEIGHTS)
    return {"peak_drift_ratio": float(np.max(np.abs(np.asarray(response.drift)) / heights)),
            "peak_absolute_acceleration": float(np.max(np.abs(np.asarray(response.acceleration)))),
            "peak_base_shear": float(np.max(np.abs(np.asarray(response.acceleration) @ np.asarray(
                TWENTY_STORY_FLOOR_MASSES)))),
            "plastic_connections": int(np.count_nonzero(np.asarray(response.peak_ductility) > 1.0)),
            "peak_ductility": float(np.max(np.asarray(response.peak_ductility))),
            "energy": float(np.max(np.abs(np.asarray(response.energy))))}


def score_frame_run(controlled: nf.FrameResponse, story_force, uncontrolled: nf.FrameResponse, t_f: float,
                    n_sensors: int, n_controller_states: int = 0,
                    devices_per_story=TWENTY_STORY_DEVICES) -> dict:
    """The criteria of one controlled run of the yielding frame against the uncontrolled one under the
    same ground, over ``[0, t_f]`` [s]: J1-J6 and J11-J17 by :func:`~jaxrl_delay.physics.criteria.criteria`
    (the whole building's weight), J7-J10 by :func:`~jaxrl_delay.physics.criteria.nonlinear_criteria`,
    in the order J1, J2, ... ``story_force`` (K, 20) [N]: each story's force over control step k
    (None: no device acts)."""
    controlled_h = response_for_criteria(controlled, story_force, None if story_force is None else devices_per_story)
    values = criteria(controlled_h, response_for_criteria(uncontrolled), TWENTY_STORY_FLOOR_MASSES,
                      TWENTY_STORY_HEIGHTS, n_sensors, n_controller_states=n_controller_states,
                      weight=TWENTY_STORY_WEIGHT, t_f=t_f)
    values.update(nonlinear_criteria(controlled, uncontrolled))
    return {name: values[name] for name in sorted(values, key=lambda n: int(n[1:]))}


def sample_runs(frame: nf.NonlinearFrame, controller: SampleLQG, grounds, *, delay_steps: int = 0,
                noise: bool = True, seed: int = 0, quantise: bool = True, max_iter: int = 60) -> list[ClosedLoopRun]:
    """:func:`closed_loop` on each of ``grounds`` (n, S + 1) [m/s^2] of one length, in one vmapped
    call, as host (numpy) runs; sensor noise from :func:`~jaxrl_delay.baselines.sample_lqg.sensor_noise`
    with ``seed`` (the same draw for every ground) when ``noise``; ``max_iter`` the frame's iteration cap."""
    per_output = int(round(nf.OUTPUT_DT / float(frame.dt)))
    grounds = np.asarray(grounds)
    n_out = (grounds.shape[1] - 1) // per_output
    draw = sensor_noise(controller, n_out, seed) if noise else np.zeros((n_out, controller.n_sensors))
    noises = np.broadcast_to(draw, (len(grounds),) + draw.shape)
    runs = jax.vmap(lambda g, n: closed_loop(frame, controller, g, delay_steps=delay_steps, noise=n,
                                             quantise=quantise, steps_per_output=per_output, max_iter=max_iter))(
        jnp.asarray(grounds), jnp.asarray(noises))
    return [_host(runs, j) for j in range(len(grounds))]


def uncontrolled_runs(frame: nf.NonlinearFrame, grounds, max_iter: int = 60) -> list[nf.FrameResponse]:
    """:func:`~jaxrl_delay.physics.nonlinear_frame.simulate` of each of ``grounds`` (n, S + 1) [m/s^2]
    (one length) with no force, in one vmapped call, as host responses."""
    per_output = int(round(nf.OUTPUT_DT / float(frame.dt)))
    free = jax.vmap(lambda g: nf.simulate(frame, g, steps_per_output=per_output, max_iter=max_iter))(
        jnp.asarray(grounds))
    return [_host(free, j) for j in range(len(grounds))]


def evaluate_ten_cases(folder: str | PathLike, controller: SampleLQG | None = None, *, delay_steps: int = 0,
                       noise: bool = True, seed: int = 0, quantise: bool = True, cases=BENCHMARK_CASES,
                       frame: nf.NonlinearFrame | None = None) -> list[CaseScore]:
    """The sample controller on the yielding frame in the benchmark's cases (default all ten), each
    scored against the uncontrolled yielding frame under the same record (one vmapped call per
    duration, controlled and uncontrolled).

    Args:
        folder: the benchmark's files (the records ``elcentro.mat`` ... ``kobe.mat``).
        controller: default :func:`sample_controller`.
        delay_steps, quantise: as :func:`closed_loop`.
        noise, seed: sensor noise from :func:`~jaxrl_delay.baselines.sample_lqg.sensor_noise` with
            ``seed`` (the same draw in every case).
        frame: default ``benchmark_frame()`` in float64 (needs ``jax_enable_x64``).
    """
    controller = sample_controller() if controller is None else controller
    frame = nf.benchmark_frame() if frame is None else frame
    by_duration: dict[float, list[int]] = {}
    for i, case in enumerate(cases):
        by_duration.setdefault(float(case.t_f), []).append(i)
    scores: list[CaseScore | None] = [None] * len(cases)
    for t_f, indices in by_duration.items():
        grounds = np.stack([case_ground(cases[i], folder, float(frame.dt)) for i in indices])
        runs = sample_runs(frame, controller, grounds, delay_steps=delay_steps, noise=noise, seed=seed,
                           quantise=quantise)
        for i, run, unc in zip(indices, runs, uncontrolled_runs(frame, grounds)):
            values = score_frame_run(run.response, run.story_force, unc, t_f, controller.n_sensors,
                                     controller.n_states, controller.devices_per_story)
            scores[i] = CaseScore(cases[i].record, float(cases[i].intensity), values, _peaks(run.response),
                                  _peaks(unc))
    return scores


def ten_case_table(scores: list[CaseScore]) -> list[str]:
    """Markdown lines: one row per criterion, one column per case, and the maximum over cases
    (J8, J9 are ``nan`` where the uncontrolled frame stays elastic)."""
    names = list(scores[0].criteria)
    head = "| criterion | " + " | ".join(f"{s.label} x{s.intensity:g}" for s in scores) + " | max |"
    lines = [head, "|---|" + "---:|" * (len(scores) + 1)]
    for name in names:
        values = [s.criteria[name] for s in scores]
        finite = [v for v in values if not (isinstance(v, float) and math.isnan(v))]
        cells = [f"{v:#.3g}" if isinstance(v, float) else f"{v}" for v in values + [max(finite)]]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines
