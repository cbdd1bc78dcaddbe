"""The benchmark's criteria J1-J16 (Ohtori et al. 2004) on held-out records, for a building run
and for the LQG reference table (:mod:`jaxrl_delay.run.lqg_reference`).

The held-out records (:data:`RECORDS`, :data:`OTHER_RECORDS`) are read whole and scaled to each
intensity (a :class:`Column`). The learned policies are rolled out in JAX over each column, keeping
the reference motion's scales (the policy must not see the test record's peaks)
(:func:`learner_criteria`); the LQG on the env's sensors and the full-state LQR, each designed for
the run's delay, are simulated on the host (:func:`baseline_criteria`); on a plant with the 20-story
layout the benchmark's sample LQG stands beside them (:func:`sample_lqg_responses`); with
``eval.bounds`` the hindsight LQR too (:func:`hindsight`). Every row is scored with
:func:`jaxrl_delay.physics.criteria.criteria` against the uncontrolled building under the same
column (:func:`score`), and keeps its drift profile (``drift_profile``: the peak drift ratio [-]
of each story, :func:`~jaxrl_delay.physics.criteria.story_drift_ratio_peaks`).

Samples. The criteria use the control samples t_k = k control_dt, k = 0 .. T-1, of the record's
T control steps: the state at t_k and the force acting over step k (right after t_k), the
convention of :func:`~jaxrl_delay.physics.response.run_closed_loop`, whose last sample
(t_T, after the last step) is left out for every row alike.

Abstention. A candidate margin's validation score is the mean over synthetic draws of
100 (1 - max(J1, J2)) (:func:`validation_scores`), never a benchmark record's.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .. import data
from ..baselines.bounds import hindsight_lqr
from ..baselines.lqg import LQGDesign, choose_r_weight, make_lqg
from ..baselines.lqg import make_full_state_lqr as make_lqr
from ..baselines.sample_lqg import SAMPLE_SENSOR_FLOORS, design_sample_lqg, modal_design_model, simulate_sample_lqg
from ..envs.structural import BuildingEnvConfig, base_law_from_lqg, make_env, make_params, without_base_law
from ..physics import response as building_response
from ..physics.benchmark_model import BENCHMARK_CASES, TWENTY_STORY_DEVICES, model_from_plant, read_benchmark_record
from ..physics.criteria import BuildingResponse, criteria, pad_to_duration, story_drift_ratio_peaks
from ..physics.ground_motion import GroundMotion, read_at2, read_text, scale
from ..physics.plant import Plant
from ..physics.response import simulate_building, substeps_for
from ..physics.sensors import Sensors, n_sensors
from .config import ConfigError, require

EVAL_SEED = 2024  # the evaluation's noise keys (shared by every run): only a noisy env draws from them
EVAL_KEYS = ("peak_drift_ratio", "peak_absolute_acceleration", "peak_force", "mean_reward")
DRIFT_PROFILE = "drift_profile"  # the criteria block's per-story peak drift ratios [-], beside the J rows
ACTING_FRACTION = "acting_fraction"  # an abstaining block's fraction of steps that command a force, per column
LQG = "lqg"
SAMPLE_LQG = "sample_lqg"  # the benchmark's sample LQG (baselines.sample_lqg), on a plant with the 20-story layout
SAMPLE_LQG_MODES = 10  # its design model: the plant's first 10 modes, as red_mod.mat's 20 states
LQR_FULL_STATE = "lqr_full_state"
LQR_HINDSIGHT = "lqr_hindsight"  # eval.bounds: the full-state LQR chosen per record in hindsight (baselines.bounds)
UNCONTROLLED = "uncontrolled"


@dataclasses.dataclass(frozen=True)
class RecordSpec:
    """A record: its label, file name in the records folder, reader and intensities."""

    label: str
    filename: str
    read: Callable[[Path], GroundMotion]
    intensities: tuple[float, ...]
    note: str
    duration: float | None = None  # t_f [s]: the record is zero-padded to it (the benchmark's own files)


def _fdz(column: int, name: str) -> Callable[[Path], GroundMotion]:
    """The reader of one column of an FDZ record file (two columns, cm/s^2 at 0.005 s)."""
    return lambda path: read_text(path, dt=0.005, units="cm/s2", column=column, name=name)


RECORDS: tuple[RecordSpec, ...] = (
    RecordSpec("El Centro", "RSN6_IMPVALL.I_I-ELC180.AT2", read_at2, (0.5, 1.0, 1.5),
               "El Centro 1940 N-S (Imperial Valley, array #9, 180 deg), PEER NGA-West2 AT2"),
    RecordSpec("Kobe", "FDZ_kobe_JMA_FN_FP.txt",
               _fdz(column=0, name="Kobe 1995 JMA FN"),
               (0.5, 1.0), "Kobe 1995, JMA station, column 0 (fault-normal), cm/s^2 at 0.005 s"),
    RecordSpec("Northridge", "FDZ_northridge_sylmar_FN_FP.txt",
               _fdz(column=0, name="Northridge 1994 Sylmar FN"),
               (0.5, 1.0), "Northridge 1994, Sylmar station, column 0 (fault-normal), cm/s^2 at 0.005 s"),
)

# Records a building run may also be scored on (env.records), outside the benchmark's set: the other
# components in the same files and the paper's Landers station, e.g. to confirm on records that no
# choice of configuration was made on.
OTHER_RECORDS: tuple[RecordSpec, ...] = (
    RecordSpec("Kobe FP", "FDZ_kobe_JMA_FN_FP.txt",
               _fdz(column=1, name="Kobe 1995 JMA FP"),
               (0.5, 1.0), "Kobe 1995, JMA station, column 1 (fault-parallel), cm/s^2 at 0.005 s"),
    RecordSpec("Northridge FP", "FDZ_northridge_sylmar_FN_FP.txt",
               _fdz(column=1, name="Northridge 1994 Sylmar FP"),
               (0.5, 1.0), "Northridge 1994, Sylmar station, column 1 (fault-parallel), cm/s^2 at 0.005 s"),
    RecordSpec("Landers LCN260", "RSN879_LANDERS_LCN260.AT2", read_at2, (0.5, 1.0),
               "Landers 1992, Lucerne station, 260 deg (the paper's record), PEER NGA-West2 AT2"),
    RecordSpec("Landers LCN345", "RSN879_LANDERS_LCN345.AT2", read_at2, (0.5, 1.0),
               "Landers 1992, Lucerne station, 345 deg, PEER NGA-West2 AT2"),
)



def _benchmark_specs() -> tuple[RecordSpec, ...]:
    """The benchmark's own four record files (a user's copy: none ships), each at the intensities of
    its cases in :data:`~jaxrl_delay.physics.benchmark_model.BENCHMARK_CASES`, zero-padded to the
    case's t_f as ``EvalNLBM.m`` scores them."""
    specs = {}
    for case in BENCHMARK_CASES:
        label = f"benchmark {case.record}"
        spec = specs.get(label)
        intensities = (spec.intensities if spec else ()) + (case.intensity,)
        specs[label] = RecordSpec(label, case.file, read_benchmark_record, intensities,
                                  f"the benchmark's own {case.file} (Ohtori et al. 2004), zero-padded to "
                                  f"t_f = {case.t_f:g} s", case.t_f)
    return tuple(specs.values())


# The benchmark's ten cases on its own record files: a second, openly named evaluation set beside the
# NGA records above (the benchmark's Hachinohe is only here).
BENCHMARK_FILE_RECORDS: tuple[RecordSpec, ...] = _benchmark_specs()


def record_specs() -> dict[str, RecordSpec]:
    """Every record a building run may be scored on, by label."""
    return {spec.label: spec for spec in RECORDS + OTHER_RECORDS + BENCHMARK_FILE_RECORDS}

@dataclasses.dataclass(frozen=True)
class Column:
    """One held-out evaluation: a benchmark record at an intensity (a multiple of the record)."""

    record: str
    intensity: float
    motion: GroundMotion  # already scaled

    @property
    def label(self) -> str:
        return f"{self.record} x{self.intensity:g}"


def columns_spec(e) -> list[tuple]:
    """``[(RecordSpec, intensities)]`` of ``env.records`` / ``env.intensities`` (nothing read)."""
    specs = record_specs()
    records = list(e.records)
    require(len(records) > 0, "env.records", records, "needs at least one record")
    require(len(set(records)) == len(records), "env.records", records, "has repeats")
    for r in records:
        require(r in specs, "env.records", r, f"each record must be one of {list(specs)}")
    if e.intensities is None:
        intensities = [specs[r].intensities for r in records]
    else:
        intensities = [list(i) for i in e.intensities]
        require(len(intensities) == len(records), "env.intensities", intensities,
                f"needs one list per record ({len(records)})")
        for row in intensities:
            require(len(row) > 0 and all(float(i) > 0 for i in row), "env.intensities", intensities,
                    "each record's intensities must be positive multiples of the record")
    return [(specs[r], tuple(float(i) for i in row)) for r, row in zip(records, intensities)]


def env_sensors(config: BuildingEnvConfig, building: Plant) -> Sensors:
    """The env's sensors, as the LQG measures them."""
    if config.full_state:
        return Sensors(state=True, ground=config.observe_ground)
    floors = tuple(range(building.n_floors)) if config.accelerometer_floors is None else config.accelerometer_floors
    return Sensors(acceleration_floors=floors, drift_stories=config.drift_stories, ground=config.observe_ground)


def load_columns(folder, specs) -> list[Column]:
    """The held-out records, scaled to each intensity: each read from ``folder``
    (``env.records_folder``) when it is set, else looked up by file name
    (:func:`jaxrl_delay.data.locate`: ``$JAXRL_DELAY_RECORDS``, the shipped records, ...)."""
    columns = []
    for spec, intensities in specs:
        try:
            path = data.locate(spec.filename, folder, spec.label)
        except data.RecordNotFound as err:
            raise ConfigError(f"env.records: {err}") from None
        try:
            motion = spec.read(path)
        except (OSError, ValueError) as err:
            raise ConfigError(f"env.records: cannot read {spec.label!r} from {path}: {err}") from None
        if spec.duration is not None:
            motion = pad_to_duration(motion, spec.duration)
        columns += [Column(spec.label, i, scale(motion, i)) for i in intensities]
    return columns



# ----------------------------------------------------------------------------- scoring


def _states_and_forces(state, info):
    """What a linear building's history rollout keeps of a step: the state after it and the force
    acting over it."""
    return state.x, info["force_applied"]


def _rollout(env, greedy, params, env_params, keep=None):
    """One greedy episode: ``(rewards (T,), step metrics {k: (T,)}, whether each step's action is
    nonzero (T,), kept (T, ...) or None)``: a plain env's nonzero action commands a force, a
    residual env's corrects its base law; ``keep(state after the step, info)`` says what else to
    stack per step, and the final state comes back with it."""
    keys = jax.random.split(jax.random.PRNGKey(EVAL_SEED), env.episode_steps + 1)
    obs, state = env.reset(keys[0], env_params)

    def body(carry, key):
        state, obs = carry
        action = greedy(params, obs)
        obs, state, reward, _, _, info = env.step(key, state, action, env_params)
        kept = None if keep is None else keep(state, info)
        return (state, obs), (reward, env.step_metrics(info, env_params), jnp.any(action != 0), kept)

    (final, _), (rewards, metrics, acting, kept) = jax.lax.scan(body, (state, obs), keys[1:])
    return rewards, metrics, acting, (final, kept)


def _peaks(rewards, metrics) -> dict:
    return {"peak_drift_ratio": metrics["drift_ratio"].max(),
            "peak_absolute_acceleration": metrics["absolute_acceleration"].max(),
            "peak_force": metrics["force"].max(), "mean_reward": rewards.mean()}


def make_peak_evaluator(env, greedy):
    """``fn(params, env_batch) -> {key: (runs,)}``: the peak story drift ratio [-], peak absolute
    floor acceleration [m/s^2] and peak device force [N] of each run's greedy episode, and its
    mean reward (one jitted program over the runs)."""
    def episode(params, env_params):
        rewards, metrics, _, _ = _rollout(env, greedy, params, env_params)
        return _peaks(rewards, metrics)

    return jax.jit(jax.vmap(episode))


def with_margin(abstaining):
    """An abstaining policy ``abstaining(learner_params, obs, margin)`` as a greedy one,
    ``policy((learner_params, margin), obs)``, so that each run carries its own margin."""
    return lambda params_and_margin, obs: abstaining(params_and_margin[0], obs, params_and_margin[1])


def make_abstaining_evaluator(env, abstaining):
    """``fn(learner_params, margin (runs,), env_batch) -> {key: (runs,)}``: :func:`make_peak_evaluator`'s
    peaks of each run's abstaining greedy episode at its own margin (``inf``: never act), and the
    fraction of its steps whose action is nonzero (``acting_fraction``: that command a force, or in
    a residual env that correct the base law)."""
    policy = with_margin(abstaining)

    def episode(params, margin, env_params):
        rewards, metrics, acting, _ = _rollout(env, policy, (params, margin), env_params)
        return {**_peaks(rewards, metrics), "acting_fraction": acting.mean()}

    return jax.jit(jax.vmap(episode))


def make_history_rollout(env, policy, keep=_states_and_forces):
    """``fn(params, env_batch) -> (kept, acting fractions (runs,), final states)`` of each run's
    episode under ``policy(params_i, obs)``: ``keep(state, info)`` stacked over the steps (by
    default the state after each step (runs, T, n_x) and the force acting over it (runs, T,
    n_devices)), the fraction of steps whose action is nonzero, and the state the episode ends in."""
    def episode(params, env_params):
        _, _, acting, (final, kept) = _rollout(env, policy, params, env_params, keep)
        return kept, acting.mean(), final

    return jax.jit(jax.vmap(episode))


def response_from_rollout(building: Plant, states_after, forces, lagged: bool, control_dt: float):
    """The :class:`BuildingResponse` at t_0 .. t_{T-1} of a rollout (see the module docstring):
    the state from rest then after each step but the last, the force acting over each step."""
    n = building.n_floors
    states_after = np.asarray(states_after, np.float64)
    states = np.vstack([np.zeros((1, states_after.shape[1])), states_after[:-1]])
    acting = states[:, 2 * n:] if lagged else np.asarray(forces, np.float64)
    a, b, _ = building.state_space()
    return BuildingResponse(
        displacement=states[:, :n], velocity=states[:, n:2 * n],
        absolute_acceleration=states[:, :2 * n] @ a[n:].T + acting @ b[n:].T,
        device_force=acting, device_stroke=states[:, :n] @ building.devices,
        device_velocity=states[:, n:2 * n] @ building.devices, dt=control_dt)


def first_samples(response: BuildingResponse, count: int) -> BuildingResponse:
    """``response`` on its first ``count`` samples (every history it holds)."""
    fields = ("displacement", "velocity", "absolute_acceleration", "device_force", "device_stroke", "device_velocity",
              "relative_acceleration", "ground_acceleration")
    return dataclasses.replace(response, **{f: getattr(response, f)[:count] for f in fields
                                            if getattr(response, f) is not None})


def record_steps(motion: GroundMotion, control_dt: float) -> int:
    """The record's control steps T (its samples t_0 .. t_T lie within the record)."""
    return building_response.ground_windows(motion, control_dt, substeps_for(motion.dt, control_dt)).shape[0]


def score(plant: Plant, controlled: BuildingResponse, uncontrolled: BuildingResponse, sensors: int) -> dict:
    """The criteria J1-J16 of ``controlled`` against ``uncontrolled`` (``sensors``: J16's count); J11, J13
    and J14 divide by the whole building's weight (:attr:`Plant.weight`, every frame of it)."""
    weight = None if plant.frames == 1 else plant.weight  # None: the criteria's own sum, in its order
    return {k: (int(v) if k in ("J15", "J16") else float(v))
            for k, v in criteria(controlled, uncontrolled, np.diag(plant.mass), plant.story_heights, sensors,
                                 weight=weight).items()}


def _drift_profile(exp, response: BuildingResponse) -> list[float]:
    """The peak drift ratio [-] of each story (story 1 first) on the criteria's samples."""
    return story_drift_ratio_peaks(response, exp.plant.story_heights).tolist()


def uncontrolled_response(exp, column: Column) -> BuildingResponse:
    motion = column.motion
    return first_samples(simulate_building(exp.plant, motion, None, exp.env_config.control_dt),
                         record_steps(motion, exp.env_config.control_dt))


def _column_batch(exp, column: Column):
    """``(steps, env config, env params of every run)`` of one record x intensity, whole: the
    run's delay, the reference's scales (the policy must not see the test record's peaks)."""
    steps = record_steps(column.motion, exp.env_config.control_dt)
    record_config = dataclasses.replace(exp.env_config, episode_steps=steps)
    per_delay = {}
    for d, reference in exp.env_params.items():
        per_delay[d] = make_params(exp.plant, column.motion, record_config, d, **exp.base_laws.get(d, {})).replace(
            sensor_scale=reference.sensor_scale, reward_scale=reference.reward_scale)
    return steps, record_config, jax.tree.map(lambda *xs: jnp.stack(xs), *[per_delay[r.delay] for r in exp.runs])


def policy_criteria(exp, policy, policy_params, n_runs: int, uncontrolled: list,
                    base: dict | None = None) -> tuple:
    """``(J rows, drift profiles, acting fractions)``, each ``[[one per column] per run]``, of
    ``policy(params_i, obs)`` (``policy_params`` batched over runs) on every record x intensity,
    against ``uncontrolled`` (the uncontrolled response per column). ``base``: a residual env's
    base-law responses, ``{delay [s]: [the host LQG's response per column]}`` (:func:`baseline_responses`).

    A run that applies no force over a whole record is the uncontrolled building there, so it is
    scored as that response (J1-J6 exactly 1); a residual run whose correction is zero over a whole
    record is its base law there (``tests/test_building_residual.py``), so it is scored as the host
    LQG's response at its delay, the ``lqg`` row's own: a float32 rollout's rounding must not put a
    switched-off policy above what it switched off to."""
    dt, lagged = exp.env_config.control_dt, exp.env_config.actuator_lag_s is not None
    params = jax.tree.map(lambda x: np.asarray(x)[:n_runs], jax.device_get(policy_params))
    rows, profiles, acting = ([[] for _ in range(n_runs)] for _ in range(3))
    rollouts = {}  # one program per record length
    for c, (column, unc) in enumerate(zip(exp.held_out, uncontrolled)):
        steps, record_config, batch = _column_batch(exp, column)
        if steps not in rollouts:
            rollouts[steps] = make_history_rollout(make_env(exp.plant, record_config), policy)
        (states, forces), fractions, _ = jax.device_get(rollouts[steps](params, batch))
        for i in range(n_runs):
            if not np.any(forces[i]):
                controlled = unc
            elif fractions[i] == 0 and base is not None:
                controlled = base[exp.runs[i].delay][c]
            else:
                controlled = response_from_rollout(exp.plant, states[i], forces[i], lagged, dt)
            rows[i].append(score(exp.plant, controlled, unc, int(exp.env.n_sensors)))
            profiles[i].append(_drift_profile(exp, controlled))
            acting[i].append(float(fractions[i]))
    return rows, profiles, acting


def learner_criteria(exp, policies: dict, n_runs: int, base: dict | None = None) -> dict:
    """The J criteria of the learned policies on every record x intensity. ``policies``:
    ``{block: (policy(params_i, obs), params batched over runs)}``, ``final`` (the greedy policies)
    and, with abstention, ``calibrated`` (each abstaining with its validated margin). Returns
    ``{"columns": [...], "uncontrolled": [J per column], block: [[J per column] per run], ...,
    "n_sensors": ..., "drift_profile": {"uncontrolled": [profile per column], block: [[profile per
    column] per run], ...}}``, a profile being the peak drift ratio [-] of each story, story 1 first;
    each block but ``final`` also has ``acting_fraction[block]``: [[the fraction of the record's
    steps whose action is nonzero, per column] per run]. ``base``: :func:`policy_criteria`'s, required
    in a residual env."""
    if exp.env.residual and base is None:
        raise ValueError("base: a residual env's criteria need its base law's responses (baseline_responses)")
    uncontrolled = [uncontrolled_response(exp, c) for c in exp.held_out]
    out = {"columns": [{"record": c.record, "intensity": c.intensity, "label": c.label} for c in exp.held_out],
           UNCONTROLLED: [score(exp.plant, u, u, 0) for u in uncontrolled], "n_sensors": int(exp.env.n_sensors),
           DRIFT_PROFILE: {UNCONTROLLED: [_drift_profile(exp, u) for u in uncontrolled]}}
    for block, (policy, params) in policies.items():
        out[block], out[DRIFT_PROFILE][block], acting = policy_criteria(exp, policy, params, n_runs, uncontrolled,
                                                                        base if exp.env.residual else None)
        if block != "final":
            out.setdefault(ACTING_FRACTION, {})[block] = acting
    return out


def calibrated_policy(abstaining, learner_params, margins):
    """``(policy, params)`` for :func:`learner_criteria`: each run abstaining with its margin."""
    return with_margin(abstaining), (learner_params, jnp.asarray(margins, jnp.float32))



# ----------------------------------------------------------------------------- abstention


def validation_scores(abstaining_fn, learner_params, candidates, windows, env_batch, n_runs: int,
                      residual: bool = False, switch_off=without_base_law) -> dict:
    """Each candidate margin's score per run on the validation draws, by the benchmark's own rule.

    On each draw (``windows``: (draws, T, substeps + 1) ground windows [m/s^2], in place of the
    reference motion; each run keeps its delay and the reference's scales, as in training), J1 is
    the abstaining policy's peak drift ratio over the building's under zero force and J2 the same
    of the peak absolute floor acceleration; a candidate's score is the mean over the draws of
    100 (1 - max(J1, J2)). ``abstaining_fn``: :func:`make_abstaining_evaluator`'s. ``candidates[0]``
    must be inf (never act). In a plain env its rollout is the zero-force reference itself, so its
    J1 = J2 = 1 and its score 0, exactly. In a ``residual`` env never correcting leaves the base law
    (the LQG) acting, so the zero-force reference is a rollout of its own with the base law switched
    off (``switch_off``, default :func:`~jaxrl_delay.envs.structural.without_base_law`; the yielding
    env's is its own) and never correcting scores what the base law scores on the draw. Returns ``{"validation_score": (runs, candidates), "validation_j1" and
    "validation_j2": (runs, candidates, draws)}``.
    """
    if not np.isinf(candidates[0]):
        raise ValueError(f"candidates: the first must be inf (never act), got {candidates[0]!r}")
    padded = env_batch.delay.shape[0]
    never = jnp.full((padded,), np.inf, jnp.float32)
    j = np.zeros((2, n_runs, len(candidates), len(windows)))
    for k, w in enumerate(windows):
        batch = env_batch.replace(ground_windows=jnp.broadcast_to(w, (padded,) + w.shape).astype(
            env_batch.ground_windows.dtype))
        peaks = [jax.device_get(abstaining_fn(learner_params, jnp.full((padded,), c, jnp.float32), batch))
                 for c in candidates]
        zero_force = jax.device_get(abstaining_fn(learner_params, never, switch_off(batch))) \
            if residual else peaks[0]
        for c, p in enumerate(peaks):
            for i, key in enumerate(("peak_drift_ratio", "peak_absolute_acceleration")):
                j[i, :, c, k] = np.asarray(p[key], np.float64)[:n_runs] / np.asarray(zero_force[key], np.float64)[:n_runs]
    return {"validation_score": (100.0 * (1.0 - np.maximum(j[0], j[1]))).mean(axis=-1),
            "validation_j1": j[0], "validation_j2": j[1]}


def lqg_design(building: Plant, control_dt: float, design: LQGDesign = LQGDesign()) -> LQGDesign:
    """The LQG rows' design: ``design``'s weights (default: the rule's), its force weight, where
    unset, chosen for the building's caps."""
    if design.r_weight is not None:
        return design
    return dataclasses.replace(design, r_weight=choose_r_weight(building, control_dt, design))


def hindsight(plant: Plant, motion: GroundMotion, rule: LQGDesign, uncontrolled: BuildingResponse,
              control_dt: float, delay_steps: int, actuator_lag_s=None, samples: int | None = None):
    """The full-state LQR with the exact predictor whose weights are chosen on ``motion`` itself for
    the smallest J1, doing nothing included (:func:`jaxrl_delay.baselines.bounds.hindsight_lqr`: an
    optimistic per-record selection in hindsight, not a controller), each candidate scored on its
    first ``samples`` samples (None: all) against ``uncontrolled``."""
    states = n_sensors(plant, Sensors.full_state())
    cut = (lambda r: r) if samples is None else (lambda r: first_samples(r, samples))
    return hindsight_lqr(plant, motion, rule, lambda r: score(plant, cut(r), uncontrolled, states), control_dt,
                         delay_steps, actuator_lag_s, nothing=score(plant, uncontrolled, uncontrolled, 0))


def residual_base_laws(building: Plant, sensors: Sensors, config: BuildingEnvConfig, delays) -> dict:
    """``{delay [s]: BaseLaw arrays}``: a residual env's base law per delay, the LQG of the
    ``lqg`` rows (:func:`baseline_criteria`) on the env's sensors, designed for that delay, so a
    zero correction is that row's controller. A plain env with ``observe_predicted`` runs only its
    filter, to estimate and predict: its feedback commands nothing (the env adds the base command
    only when it is a residual)."""
    design = lqg_design(building, config.control_dt)
    return {d: base_law_from_lqg(make_lqg(building, sensors, config.control_dt, config.delay_steps(d), design),
                                 config.d_max_steps) for d in delays}


def has_twenty_story_layout(plant: Plant) -> bool:
    """Whether ``plant`` has the benchmark's 20-story layout (20 floors, devices 4, 2, 2, 1, ... per
    story, one cap for all), on which the sample LQG row is scored."""
    if plant.n_floors != len(TWENTY_STORY_DEVICES) or plant.story_heights is None:
        return False
    try:
        return model_from_plant(plant).devices_per_story == TWENTY_STORY_DEVICES
    except ValueError:  # a device that is not a story device, or caps that differ
        return False


def _baseline_sensors(exp) -> dict:
    sensors = {LQG: exp.sensors, LQR_FULL_STATE: Sensors.full_state()}
    if has_twenty_story_layout(exp.plant):  # the sample controller's own accelerometers, no ground sensor
        sensors[SAMPLE_LQG] = Sensors(acceleration_floors=SAMPLE_SENSOR_FLOORS, ground=False)
    return sensors


def sample_lqg_responses(plant: Plant, columns: list, delay_steps: dict, control_dt: float,
                         actuator_lag_s: float | None = None) -> dict:
    """``{delay [s]: [Response per column]}``: the benchmark's sample LQG (``ctrlr_20.m``,
    :func:`~jaxrl_delay.baselines.sample_lqg.design_sample_lqg`) designed on the plant's first
    :data:`SAMPLE_LQG_MODES` modes (:func:`~jaxrl_delay.baselines.sample_lqg.modal_design_model`, the
    20-state model the benchmark designs on) at the env's control step (the benchmark's 0.01 s in the
    study configs), simulated on the plant's exact model with the benchmark's sensor noise (seed :data:`EVAL_SEED`) and 16-bit converters, the run's delay
    as extra command delay on top of its one-sample latency, and the env's actuator lag, on the
    criteria's samples. The controller is the same at every delay (the benchmark's, not redesigned).
    ``columns``: the held-out :class:`Column` s; ``delay_steps``: delay [s] -> control steps."""
    model = model_from_plant(plant)
    controller = design_sample_lqg(modal_design_model(model, SAMPLE_LQG_MODES), control_dt)
    out = {}
    for d, steps in delay_steps.items():
        out[d] = []
        for c in columns:
            run = simulate_sample_lqg(model, controller, c.motion, noise_seed=EVAL_SEED,
                                      delay_steps=steps, actuator_lag_s=actuator_lag_s)
            out[d].append(first_samples(run.response, record_steps(c.motion, control_dt)))
    return out


def baseline_responses(exp) -> dict:
    """``{"lqg": {delay [s]: [BuildingResponse per column]}, "lqr_full_state": ...}``: the LQG on the
    env's sensors and the full-state LQR, each designed for the delay, simulated on the host in
    float64 under the env's actuator lag, noise-free (see :mod:`jaxrl_delay.run.lqg_reference`), on
    the criteria's samples; on a plant with the 20-story layout also ``"sample_lqg"``
    (:func:`sample_lqg_responses`)."""
    config, b = exp.env_config, exp.plant
    dt = config.control_dt
    design = lqg_design(b, dt)
    sensors = _baseline_sensors(exp)
    out = {LQG: {}, LQR_FULL_STATE: {}}
    for d in exp.env_params:
        steps = config.delay_steps(d)
        for key, controller in ((LQG, make_lqg(b, sensors[LQG], dt, steps, design)),
                                (LQR_FULL_STATE, make_lqr(b, dt, steps, design))):
            out[key][d] = [first_samples(simulate_building(b, c.motion, controller, dt, steps, config.actuator_lag_s,
                                                           sensors[key]), record_steps(c.motion, dt))
                           for c in exp.held_out]
    if SAMPLE_LQG in sensors:
        out[SAMPLE_LQG] = sample_lqg_responses(b, exp.held_out, {d: config.delay_steps(d) for d in exp.env_params},
                                               dt, config.actuator_lag_s)
    return out


def baseline_criteria(exp, responses: dict | None = None) -> dict:
    """``{"lqg": {delay: [J per column]}, "lqr_full_state": ..., "lqg_r_weight": r, "n_sensors": ...,
    "drift_profile": {"lqg": {delay: [profile per column]}, "lqr_full_state": ...}}`` of
    :func:`baseline_responses` (``responses``, simulated here when None; ``"sample_lqg"`` too where it
    has one, J16 its 5 accelerometers); a profile is the peak drift ratio [-] of each story, story 1 first."""
    b = exp.plant
    responses = baseline_responses(exp) if responses is None else responses
    sensors = _baseline_sensors(exp)
    design = lqg_design(b, exp.env_config.control_dt)
    out = {LQG: {}, LQR_FULL_STATE: {}, "lqg_r_weight": float(design.r_weight),
           "n_sensors": {key: n_sensors(b, s) for key, s in sensors.items() if key in responses},
           DRIFT_PROFILE: {LQG: {}, LQR_FULL_STATE: {}}}
    for key in responses.keys() - out.keys():
        out[key], out[DRIFT_PROFILE][key] = {}, {}
    uncontrolled = [uncontrolled_response(exp, c) for c in exp.held_out]
    for key, per_delay in responses.items():
        for d, controlled in per_delay.items():
            count = n_sensors(b, sensors[key])
            out[key][str(d)] = [score(b, r, unc, count) for r, unc in zip(controlled, uncontrolled)]
            out[DRIFT_PROFILE][key][str(d)] = [_drift_profile(exp, r) for r in controlled]
    if exp.cfg.eval.bounds:
        out.update(hindsight_lqr_criteria(exp, design, uncontrolled, out[DRIFT_PROFILE]))
    return out


def hindsight_lqr_criteria(exp, rule: LQGDesign, uncontrolled: list, profiles: dict) -> dict:
    """``{"lqr_hindsight": {delay: [J per column]}, "lqr_hindsight_design": {delay: [label per
    column]}}`` (and its drift profiles added to ``profiles``): per record x intensity and delay,
    the full-state LQR with the exact predictor whose weights are chosen on that very column for the
    smallest J1, doing nothing included (:func:`jaxrl_delay.baselines.bounds.hindsight_lqr`:
    an optimistic per-record selection in hindsight, not a controller). ``rule``: the LQG rows' design."""
    b, config = exp.plant, exp.env_config
    dt = config.control_dt
    out = {LQR_HINDSIGHT: {}, LQR_HINDSIGHT + "_design": {}}
    profiles[LQR_HINDSIGHT] = {}
    for d in exp.env_params:
        rows, designs, drift = [], [], []
        for column, unc in zip(exp.held_out, uncontrolled):
            steps = record_steps(column.motion, dt)
            chosen = hindsight(b, column.motion, rule, unc, dt, config.delay_steps(d), config.actuator_lag_s, steps)
            rows.append(chosen.scores)
            designs.append("nothing" if chosen.candidate is None else chosen.candidate.label)
            drift.append(_drift_profile(exp, unc if chosen.response is None else first_samples(chosen.response, steps)))
        out[LQR_HINDSIGHT][str(d)], out[LQR_HINDSIGHT + "_design"][str(d)] = rows, designs
        profiles[LQR_HINDSIGHT][str(d)] = drift
    return out
