"""``env=building``: continuous learners on a benchmark building, scored on held-out records.

The building is :func:`jaxrl_delay.physics.presets.benchmark_building` (``env.building``,
``env.devices_per_story``, ``env.force_cap`` [N]) and the env is :mod:`jaxrl_delay.envs.structural`:
one action in [-1, 1] per device, the sensors' readings, the commands delayed by ``grid.delays``
[s] (whole control steps), optionally a first-order actuator lag. ``observe=pending``
appends the commands in flight, ``observe=predicted`` the state predicted through them from
the LQG's Kalman estimate on the env's sensors (:mod:`jaxrl_delay.envs.structural`). Only continuous
learners (TD3, SAC, BPQL) act on it.

Protocol (held out). Every training episode is a fresh synthetic Clough-Penzien draw
(:func:`jaxrl_delay.run.episodes.synthetic_episode_params`, ``ground_motion=synthetic``); the draw of
``ground_motion.seed`` is the reference motion that fixes the sensors' scales and the reward's
normalisers and on which the greedy policies are evaluated during training (their peak story
drift ratio [-] selects the best of training, lower is better). The benchmark records
(``env.records`` at ``env.intensities``, read as :mod:`jaxrl_delay.run.lqg_reference` reads
them) are never trained on: at the end every final greedy policy is rolled out in JAX over each
whole record x intensity, keeping the reference's scales (the policy must not see the test
record's peaks), and scored with :func:`jaxrl_delay.physics.criteria.criteria` against the
uncontrolled building under the same record. Beside them, the LQG controller on the env's
sensors and the full-state LQR (:mod:`jaxrl_delay.baselines.lqg`), each designed for the run's
delay (the commands in flight in its model), are simulated on the host
(:func:`jaxrl_delay.physics.response.simulate_building`) and scored the same way. Beside
each row of criteria, the criteria block keeps its drift profile (``drift_profile``: the peak drift
ratio [-] of each story, :func:`~jaxrl_delay.physics.criteria.story_drift_ratio_peaks`), which
:func:`jaxrl_delay.analysis.report.figure_drift_profile` draws.

Abstention (``abstain=validated``). Each run's final greedy policy may also abstain (command
zero force wherever its critic's advantage over zero force is at most margin x |Q(zero)|), with
the margin, or "never act", chosen per run on ``abstain.validation_motions`` synthetic draws from
the training distribution (:func:`jaxrl_delay.run.episodes.validation_windows`), never on a benchmark record:
the score of a candidate is the mean over the draws of 100 (1 - max(J1, J2)), J1 and J2 its peak
drift ratio and peak absolute acceleration over the zero-force building's on that draw
(:func:`validation_scores`), so never acting scores 0. The abstaining policies are then scored on
every record x intensity as the final ones (``criteria["calibrated"]``, :func:`learner_criteria`).
With a residual (``residual=lqg``) abstaining means a zero correction, so the LQG acts
alone: never correcting is then scored as the LQG, on the draws by rollout and on a record as the
``lqg`` row's own response.

Samples. The criteria use the control samples t_k = k control_dt, k = 0 .. T-1, of the record's
T control steps: the state at t_k and the force acting over step k (right after t_k), the
convention of :func:`~jaxrl_delay.physics.response.run_closed_loop`, whose last sample
(t_T, after the last step) is left out for every row alike.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..baselines.bounds import hindsight_lqr
from ..baselines.lqg import LQGDesign, choose_r_weight, make_lqg
from ..baselines.lqg import make_full_state_lqr as make_lqr
from ..envs.structural import BuildingEnvConfig, base_law_from_lqg, make_env, make_params, without_base_law
from ..learn.trainer import RunParams, TrainSpec
from ..physics import response as building_response
from ..physics.response import simulate_building, substeps_for
from ..physics.sensors import Sensors, n_sensors
from ..physics.plant import Plant as Building
from ..physics.presets import BENCHMARK_BUILDINGS, benchmark_building
from ..physics.criteria import BuildingResponse, criteria, story_drift_ratio_peaks
from ..physics.ground_motion import GroundMotion, scale
from .config import (BUILDING_ENV_ID, Config, ConfigError, budget_slots, delay_line_steps, residual_base,
                     refuse_impossible_delays, require, validate_common, validate_seeds)
from .contract import EvalSet, Run, build_grid, chosen_margins
from .episodes import (EpisodeExperiment, build_motion, check_validation_sampling, episode_train_spec,
                       synthetic_episode_params, validation_sampler)
from .tracking import TrackingConfig

EVAL_SEED = 2024  # the evaluation's noise keys (shared by every run): only a noisy env draws from them
EVAL_KEYS = ("peak_drift_ratio", "peak_absolute_acceleration", "peak_force", "mean_reward")
DRIFT_PROFILE = "drift_profile"  # the criteria block's per-story peak drift ratios [-], beside the J rows
ACTING_FRACTION = "acting_fraction"  # an abstaining block's fraction of steps that command a force, per column
LQG = "lqg"
LQR_FULL_STATE = "lqr_full_state"
LQR_HINDSIGHT = "lqr_hindsight"  # eval.bounds: the full-state LQR chosen per record in hindsight (baselines.bounds)
UNCONTROLLED = "uncontrolled"


@dataclasses.dataclass(frozen=True)
class Column:
    """One held-out evaluation: a benchmark record at an intensity (a multiple of the record)."""

    record: str
    intensity: float
    motion: GroundMotion  # already scaled

    @property
    def label(self) -> str:
        return f"{self.record} x{self.intensity:g}"


@dataclasses.dataclass
class BuildingExperiment(EpisodeExperiment):
    """Everything one env=building program trains and evaluates (built by :func:`build`)."""

    cfg: Config
    building: Building
    env_config: BuildingEnvConfig
    env: object  # BuildingEnv
    motion: GroundMotion  # the synthetic reference draw
    agent: object
    tracking: TrackingConfig
    runs: list[Run]
    env_params: dict  # {delay [s]: BuildingEnvParams on the reference motion}
    run_params: RunParams
    l_max: int
    n_slots: int
    columns: list[Column]
    sensors: Sensors  # the env's sensors, as the LQG measures them
    train_spec: TrainSpec
    residual_base: str | None

    family = "building"
    eval_keys = EVAL_KEYS
    selection = ("peak_drift_ratio", False)  # best of training: the lowest peak drift ratio on the reference
    filters: dict = dataclasses.field(default_factory=dict)  # no filtered method on a building
    base_laws: dict = dataclasses.field(default_factory=dict)  # residual: {delay [s]: the LQG's BaseLaw arrays}

    def describe(self) -> str:
        b = self.building
        return (f"building {b.name} ({b.n_floors} floors, f1 = {b.natural_frequencies_hz[0]:.3g} Hz, "
                f"{b.n_devices} devices); {self.env.n_sensors} sensors; {self.n_slots} episodes of "
                f"{self.env.episode_steps} steps on fresh synthetic motions; held out: "
                f"{', '.join(c.label for c in self.columns)}")

    def make_evaluators(self, greedy):
        """``(during, final)``: ``fn(params, env_batch, index) -> {key: (runs,)}`` of the greedy
        policies over one episode of the reference motion (deterministic but for the env's noise,
        drawn from keys every run shares)."""
        fn = make_peak_evaluator(self.env, greedy)
        evaluate = lambda params, env, index=None: fn(params, env)  # noqa: E731
        return evaluate, evaluate

    def make_abstaining_evaluator(self):
        return make_abstaining_evaluator(self.env, self.train_spec.learner.abstain)

    def eval_sets(self, run_params) -> dict:
        """The synthetic reference draw only: the held-out records are scored by :meth:`extra_results`."""
        return {self.motion.name or "synthetic reference": EvalSet("training_reference", run_params.env, None)}

    def reference_rows(self, eval_sets) -> dict:
        return {}  # the model-based rows are criteria on the held-out records (extra_results)

    def validation_scores(self, abstaining, params, candidates, run_params) -> dict:
        return validation_scores(abstaining, params, candidates, self.validation_windows(), run_params.env,
                                 len(self.runs), residual=self.env.residual)

    def extra_results(self, params, calibration) -> dict:
        """The building's summary and its ``criteria``: the J criteria of every final greedy policy on
        every held-out record x intensity (with a ``calibration`` block, also of each abstaining with its
        chosen margin: ``calibrated``), the uncontrolled building's, and the LQG and full-state LQR rows
        per delay."""
        learner = self.train_spec.learner
        policies = {"final": (learner.greedy, params)}
        if calibration is not None:
            policies["calibrated"] = calibrated_policy(learner.abstain, params, chosen_margins(calibration))
        baselines = baseline_responses(self)  # a residual's switched-off correction is the lqg row
        criteria = learner_criteria(self, policies, len(self.runs), base=baselines[LQG])
        criteria["baselines"] = baseline_criteria(self, baselines)
        return dict(building=self.summary(), criteria=criteria, motion=self.motion.name,
                    control_dt=self.env_config.control_dt)

    def figure_data(self, params, run_params, history) -> None:
        return None  # the peak drift profile is drawn from results.json alone

    def summary(self) -> dict:
        """What results.json keeps of the building and its sensors (floors numbered from 1)."""
        b, c = self.building, self.env_config
        floors = list(range(b.n_floors)) if c.accelerometer_floors is None else list(c.accelerometer_floors)
        return {
            "name": b.name, "n_floors": b.n_floors, "n_devices": b.n_devices,
            "devices_per_story": np.count_nonzero(b.devices > 0, axis=1).tolist() if b.devices.size else [],
            "force_caps": np.asarray(b.force_caps).tolist(), "weight": float(b.weight),
            "frequencies_hz": np.asarray(b.natural_frequencies_hz[:3]).tolist(),
            "accelerometer_floors": [] if c.full_state else [f + 1 for f in floors],
            "drift_stories": [s + 1 for s in c.drift_stories], "observe_ground": c.observe_ground,
            "full_state": c.full_state, "noise_rms": c.noise_rms, "actuator_lag_s": c.actuator_lag_s,
            "correction_scale": c.correction_scale,
            "n_sensors": int(self.env.n_sensors), "reference_motion": self.motion.name,
            "records": [{"record": col.record, "intensity": col.intensity, "pga": float(col.motion.pga)}
                        for col in self.columns],
        }


# ----------------------------------------------------------------------------- evaluation in JAX


def _rollout(env, greedy, params, env_params):
    """One greedy episode: ``(rewards (T,), step metrics {k: (T,)}, states after each step (T, n_x),
    forces acting over each step (T, n_devices), whether each step's action is nonzero (T,))``: a
    plain env's nonzero action commands a force, a residual env's corrects its base law."""
    keys = jax.random.split(jax.random.PRNGKey(EVAL_SEED), env.episode_steps + 1)
    obs, state = env.reset(keys[0], env_params)

    def body(carry, key):
        state, obs = carry
        action = greedy(params, obs)
        obs, state, reward, _, _, info = env.step(key, state, action, env_params)
        return (state, obs), (reward, env.step_metrics(info, env_params), state.x, info["force_applied"],
                              jnp.any(action != 0))

    return jax.lax.scan(body, (state, obs), keys[1:])[1]


def _peaks(rewards, metrics) -> dict:
    return {"peak_drift_ratio": metrics["drift_ratio"].max(),
            "peak_absolute_acceleration": metrics["absolute_acceleration"].max(),
            "peak_force": metrics["force"].max(), "mean_reward": rewards.mean()}


def make_peak_evaluator(env, greedy):
    """``fn(params, env_batch) -> {key: (runs,)}``: the peak story drift ratio [-], peak absolute
    floor acceleration [m/s^2] and peak device force [N] of each run's greedy episode, and its
    mean reward (one jitted program over the runs)."""
    def episode(params, env_params):
        rewards, metrics, _, _, _ = _rollout(env, greedy, params, env_params)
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
        rewards, metrics, _, _, acting = _rollout(env, policy, (params, margin), env_params)
        return {**_peaks(rewards, metrics), "acting_fraction": acting.mean()}

    return jax.jit(jax.vmap(episode))


def make_history_rollout(env, policy):
    """``fn(params, env_batch) -> (states (runs, T, n_x), forces (runs, T, n_devices), acting
    fractions (runs,))`` of each run's episode under ``policy(params_i, obs)``: the state after each
    step, the force acting over it, and the fraction of steps whose action is nonzero."""
    def episode(params, env_params):
        _, _, states, forces, acting = _rollout(env, policy, params, env_params)
        return states, forces, acting.mean()

    return jax.jit(jax.vmap(episode))


def response_from_rollout(building: Building, states_after, forces, lagged: bool, control_dt: float):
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
    """``response`` on its first ``count`` samples."""
    return dataclasses.replace(response, **{f: getattr(response, f)[:count] for f in (
        "displacement", "velocity", "absolute_acceleration", "device_force", "device_stroke", "device_velocity")})


def record_steps(motion: GroundMotion, control_dt: float) -> int:
    """The record's control steps T (its samples t_0 .. t_T lie within the record)."""
    return building_response.ground_windows(motion, control_dt, substeps_for(motion.dt, control_dt)).shape[0]


def _score(exp: BuildingExperiment, controlled: BuildingResponse, uncontrolled: BuildingResponse, sensors: int):
    b = exp.building
    return {k: (int(v) if k in ("J15", "J16") else float(v))
            for k, v in criteria(controlled, uncontrolled, np.diag(b.mass), b.story_heights, sensors).items()}


def _drift_profile(exp: BuildingExperiment, response: BuildingResponse) -> list[float]:
    """The peak drift ratio [-] of each story (story 1 first) on the criteria's samples."""
    return story_drift_ratio_peaks(response, exp.building.story_heights).tolist()


def uncontrolled_response(exp: BuildingExperiment, column: Column) -> BuildingResponse:
    motion = column.motion
    return first_samples(simulate_building(exp.building, motion, None, exp.env_config.control_dt),
                         record_steps(motion, exp.env_config.control_dt))


def _column_batch(exp: BuildingExperiment, column: Column):
    """``(steps, env config, env params of every run)`` of one record x intensity, whole: the
    run's delay, the reference's scales (the policy must not see the test record's peaks)."""
    steps = record_steps(column.motion, exp.env_config.control_dt)
    record_config = dataclasses.replace(exp.env_config, episode_steps=steps)
    per_delay = {}
    for d, reference in exp.env_params.items():
        per_delay[d] = make_params(exp.building, column.motion, record_config, d,
                                   base_law=exp.base_laws.get(d)).replace(
            sensor_scale=reference.sensor_scale, reward_scale=reference.reward_scale)
    return steps, record_config, jax.tree.map(lambda *xs: jnp.stack(xs), *[per_delay[r.delay] for r in exp.runs])


def policy_criteria(exp: BuildingExperiment, policy, policy_params, n_runs: int, uncontrolled: list,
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
    for c, (column, unc) in enumerate(zip(exp.columns, uncontrolled)):
        steps, record_config, batch = _column_batch(exp, column)
        if steps not in rollouts:
            rollouts[steps] = make_history_rollout(make_env(exp.building, record_config), policy)
        states, forces, fractions = jax.device_get(rollouts[steps](params, batch))
        for i in range(n_runs):
            if not np.any(forces[i]):
                controlled = unc
            elif fractions[i] == 0 and base is not None:
                controlled = base[exp.runs[i].delay][c]
            else:
                controlled = response_from_rollout(exp.building, states[i], forces[i], lagged, dt)
            rows[i].append(_score(exp, controlled, unc, int(exp.env.n_sensors)))
            profiles[i].append(_drift_profile(exp, controlled))
            acting[i].append(float(fractions[i]))
    return rows, profiles, acting


def learner_criteria(exp: BuildingExperiment, policies: dict, n_runs: int, base: dict | None = None) -> dict:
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
    uncontrolled = [uncontrolled_response(exp, c) for c in exp.columns]
    out = {"columns": [{"record": c.record, "intensity": c.intensity, "label": c.label} for c in exp.columns],
           UNCONTROLLED: [_score(exp, u, u, 0) for u in uncontrolled], "n_sensors": int(exp.env.n_sensors),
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
                      residual: bool = False) -> dict:
    """Each candidate margin's score per run on the validation draws, by the benchmark's own rule.

    On each draw (``windows``: (draws, T, substeps + 1) ground windows [m/s^2], in place of the
    reference motion; each run keeps its delay and the reference's scales, as in training), J1 is
    the abstaining policy's peak drift ratio over the building's under zero force and J2 the same
    of the peak absolute floor acceleration; a candidate's score is the mean over the draws of
    100 (1 - max(J1, J2)). ``abstaining_fn``: :func:`make_abstaining_evaluator`'s. ``candidates[0]``
    must be inf (never act). In a plain env its rollout is the zero-force reference itself, so its
    J1 = J2 = 1 and its score 0, exactly. In a ``residual`` env never correcting leaves the base law
    (the LQG) acting, so the zero-force reference is a rollout of its own with the base law switched
    off (:func:`~jaxrl_delay.envs.structural.without_base_law`) and never correcting scores what the LQG
    scores on the draw. Returns ``{"validation_score": (runs, candidates), "validation_j1" and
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
        zero_force = jax.device_get(abstaining_fn(learner_params, never, without_base_law(batch))) \
            if residual else peaks[0]
        for c, p in enumerate(peaks):
            for i, key in enumerate(("peak_drift_ratio", "peak_absolute_acceleration")):
                j[i, :, c, k] = np.asarray(p[key], np.float64)[:n_runs] / np.asarray(zero_force[key], np.float64)[:n_runs]
    return {"validation_score": (100.0 * (1.0 - np.maximum(j[0], j[1]))).mean(axis=-1),
            "validation_j1": j[0], "validation_j2": j[1]}


def lqg_design(building: Building, control_dt: float) -> LQGDesign:
    """The LQG rows' design: the default weights, the force weight chosen for the building's caps."""
    design = LQGDesign()
    return dataclasses.replace(design, r_weight=choose_r_weight(building, control_dt, design))


def residual_base_laws(building: Building, sensors: Sensors, config: BuildingEnvConfig, delays) -> dict:
    """``{delay [s]: BaseLaw arrays}``: a residual env's base law per delay, the LQG of the
    ``lqg`` rows (:func:`baseline_criteria`) on the env's sensors, designed for that delay, so a
    zero correction is that row's controller. A plain env with ``observe_predicted`` runs only its
    filter, to estimate and predict: its feedback commands nothing (the env adds the base command
    only when it is a residual)."""
    design = lqg_design(building, config.control_dt)
    return {d: base_law_from_lqg(make_lqg(building, sensors, config.control_dt, config.delay_steps(d), design),
                                 config.d_max_steps) for d in delays}


def _baseline_sensors(exp: BuildingExperiment) -> dict:
    return {LQG: exp.sensors, LQR_FULL_STATE: Sensors.full_state()}


def baseline_responses(exp: BuildingExperiment) -> dict:
    """``{"lqg": {delay [s]: [BuildingResponse per column]}, "lqr_full_state": ...}``: the LQG on the
    env's sensors and the full-state LQR, each designed for the delay, simulated on the host in
    float64 under the env's actuator lag, noise-free (see :mod:`jaxrl_delay.run.lqg_reference`), on
    the criteria's samples."""
    config, b = exp.env_config, exp.building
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
                           for c in exp.columns]
    return out


def baseline_criteria(exp: BuildingExperiment, responses: dict | None = None) -> dict:
    """``{"lqg": {delay: [J per column]}, "lqr_full_state": ..., "lqg_r_weight": r, "n_sensors": ...,
    "drift_profile": {"lqg": {delay: [profile per column]}, "lqr_full_state": ...}}`` of
    :func:`baseline_responses` (``responses``, simulated here when None); a profile is the peak drift
    ratio [-] of each story, story 1 first."""
    b = exp.building
    responses = baseline_responses(exp) if responses is None else responses
    sensors = _baseline_sensors(exp)
    design = lqg_design(b, exp.env_config.control_dt)
    out = {LQG: {}, LQR_FULL_STATE: {}, "lqg_r_weight": float(design.r_weight),
           "n_sensors": {key: n_sensors(b, s) for key, s in sensors.items()},
           DRIFT_PROFILE: {LQG: {}, LQR_FULL_STATE: {}}}
    uncontrolled = [uncontrolled_response(exp, c) for c in exp.columns]
    for key, per_delay in responses.items():
        for d, controlled in per_delay.items():
            out[key][str(d)] = [_score(exp, r, unc, n_sensors(b, sensors[key])) for r, unc in zip(controlled, uncontrolled)]
            out[DRIFT_PROFILE][key][str(d)] = [_drift_profile(exp, r) for r in controlled]
    if exp.cfg.eval.bounds:
        out.update(hindsight_lqr_criteria(exp, design, uncontrolled, out[DRIFT_PROFILE]))
    return out


def hindsight_lqr_criteria(exp: BuildingExperiment, rule: LQGDesign, uncontrolled: list, profiles: dict) -> dict:
    """``{"lqr_hindsight": {delay: [J per column]}, "lqr_hindsight_design": {delay: [label per
    column]}}`` (and its drift profiles added to ``profiles``): per record x intensity and delay,
    the full-state LQR with the exact predictor whose weights are chosen on that very column for the
    smallest J1, doing nothing included (:func:`jaxrl_delay.baselines.bounds.hindsight_lqr`:
    an optimistic per-record selection in hindsight, not a controller). ``rule``: the LQG rows' design."""
    b, config = exp.building, exp.env_config
    dt = config.control_dt
    states = n_sensors(b, Sensors.full_state())
    out = {LQR_HINDSIGHT: {}, LQR_HINDSIGHT + "_design": {}}
    profiles[LQR_HINDSIGHT] = {}
    for d in exp.env_params:
        rows, designs, drift = [], [], []
        for column, unc in zip(exp.columns, uncontrolled):
            steps = record_steps(column.motion, dt)
            chosen = hindsight_lqr(b, column.motion, rule, lambda r: _score(exp, first_samples(r, steps), unc, states),
                                   dt, config.delay_steps(d), config.actuator_lag_s, nothing=_score(exp, unc, unc, 0))
            rows.append(chosen.scores)
            designs.append("nothing" if chosen.candidate is None else chosen.candidate.label)
            drift.append(_drift_profile(exp, unc if chosen.response is None else first_samples(chosen.response, steps)))
        out[LQR_HINDSIGHT][str(d)], out[LQR_HINDSIGHT + "_design"][str(d)] = rows, designs
        profiles[LQR_HINDSIGHT][str(d)] = drift
    return out


# ----------------------------------------------------------------------------- validation and build


def _floor_indices(key: str, numbers, n: int, what: str) -> tuple[int, ...]:
    numbers = list(numbers)
    for f in numbers:
        require(isinstance(f, int) and not isinstance(f, bool) and 1 <= f <= n, key, numbers,
                f"{what} are numbered 1..{n} in this {n}-story building (1 = the first above the ground)")
    require(len(set(numbers)) == len(numbers), key, numbers, "has repeats")
    return tuple(f - 1 for f in numbers)


def _building(e) -> Building:
    require(e.building in BENCHMARK_BUILDINGS, "env.building", e.building, f"must be one of {list(BENCHMARK_BUILDINGS)}")
    require(e.force_cap > 0, "env.force_cap", e.force_cap, "must be a positive force [N]")
    try:
        return benchmark_building(e.building, None if e.devices_per_story is None else list(e.devices_per_story),
                                  force_cap=float(e.force_cap))
    except ValueError as err:
        raise ConfigError(f"env.devices_per_story: {err}, got {e.devices_per_story!r}") from None


def _env_config(cfg: Config, building: Building) -> BuildingEnvConfig:
    e, n = cfg.env, building.n_floors
    require(e.control_dt > 0, "env.control_dt", e.control_dt, "must be a positive number of seconds")
    floors = None if e.accelerometer_floors is None else _floor_indices(
        "env.accelerometer_floors", e.accelerometer_floors, n, "floors")
    stories = _floor_indices("env.drift_stories", e.drift_stories, n, "stories")
    try:
        config = BuildingEnvConfig(
            control_dt=float(e.control_dt), episode_steps=e.episode_steps, d_max_steps=delay_line_steps(cfg),
            actuator_lag_s=e.actuator_lag_s, accelerometer_floors=floors, drift_stories=stories,
            observe_ground=e.observe_ground, full_state=e.full_state, noise_rms=e.noise_rms,
            reward_weights=tuple(e.reward_weights), force_penalty=e.force_penalty, correction_scale=e.correction_scale,
            observe_pending=cfg.observe == "pending", observe_predicted=cfg.observe == "predicted",
            residual=cfg.residual != "none")
    except ValueError as err:
        raise ConfigError(str(err)) from None
    refuse_impossible_delays(config, cfg.grid.delays)
    return config


def _columns_spec(e) -> list[tuple]:
    """``[(RecordSpec, intensities)]`` of ``env.records`` / ``env.intensities`` (nothing read)."""
    from .lqg_reference import OTHER_RECORDS, RECORDS

    specs = {spec.label: spec for spec in RECORDS + OTHER_RECORDS}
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


def _sensors(config: BuildingEnvConfig, building: Building) -> Sensors:
    if config.full_state:
        return Sensors(state=True, ground=config.observe_ground)
    floors = tuple(range(building.n_floors)) if config.accelerometer_floors is None else config.accelerometer_floors
    return Sensors(acceleration_floors=floors, drift_stories=config.drift_stories, ground=config.observe_ground)


def validate(cfg: Config):
    """Every check of an env=building config that reads no file; returns ``(building,
    BuildingEnvConfig, the learner's config, TrackingConfig, budget in episodes, record specs)``."""
    e, agent = cfg.env, cfg.agent
    require(e.id == BUILDING_ENV_ID, "env.id", e.id, f"env=building runs {BUILDING_ENV_ID}")
    require(str(agent.learner) != "dqn", "agent.learner", str(agent.learner),
            "a building takes one continuous force per device: use a continuous learner (agent=td3, sac, ...)")
    require(cfg.residual in ("none", "lqg"), "residual", str(cfg.residual),
            "a building's residual corrects the LQG sample controller: lqg (lqr_tuned is env=structural's)")
    require("filtered" not in cfg.methods.names, "methods.names", [str(m) for m in cfg.methods.names],
            "the filtered method's response filter is probed on env=structural only")
    require(cfg.ground_motion.source == "synthetic", "ground_motion.source", cfg.ground_motion.source,
            "env=building trains on fresh synthetic motions (ground_motion=synthetic); "
            "the benchmark records (env.records) are held out")
    require(not cfg.eval.records, "eval.records", list(cfg.eval.records),
            "env=building scores the benchmark records of env.records")
    validate_seeds(cfg.grid)
    for d in cfg.grid.delays:
        require(d >= 0, "grid.delays", d, "delays must be non-negative (seconds)")
    learner, tracking = validate_common(cfg)
    building = _building(e)
    env_config = _env_config(cfg, building)
    require(env_config.episode_steps % learner.train_every == 0, "agent.train_every", learner.train_every,
            f"must divide env.episode_steps ({env_config.episode_steps})")
    try:
        make_env(building, env_config)
    except ValueError as err:
        raise ConfigError(str(err)) from None
    if cfg.abstain.margins:
        validation_sampler(env_config)
    return building, env_config, learner, tracking, budget_slots(cfg, env_config.episode_steps), _columns_spec(e)


def load_columns(folder, specs) -> list[Column]:
    """The held-out records, scaled to each intensity: each read from ``folder``
    (``env.records_folder``) when it is set, else looked up by file name
    (:func:`jaxrl_delay.data.locate`: ``$JAXRL_DELAY_RECORDS``, the shipped records, ...)."""
    from .. import data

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
        columns += [Column(spec.label, i, scale(motion, i)) for i in intensities]
    return columns


def build(cfg: Config) -> BuildingExperiment:
    """Validate ``cfg`` (env=building), read the held-out records and build every run; raises
    ConfigError naming the key."""
    building, env_config, learner, tracking, n_slots, specs = validate(cfg)
    columns = load_columns(cfg.env.records_folder, specs)  # read before anything is built or compiled
    try:
        synthetic_episode_params(cfg.ground_motion, env_config)
    except ValueError as err:
        raise ConfigError(f"env.control_dt: {err}") from None
    motion = build_motion(cfg.ground_motion)
    env = make_env(building, env_config)
    delays = [float(d) for d in cfg.grid.delays]
    sensors = _sensors(env_config, building)
    base_laws = residual_base_laws(building, sensors, env_config, delays) \
        if env_config.residual or env_config.observe_predicted else {}
    env_params = {d: make_params(building, motion, env_config, d, base_law=base_laws.get(d))
                  for d in delays}
    if cfg.abstain.margins:
        check_validation_sampling(env_config, env_params[delays[0]])
    steps = {d: env_config.delay_steps(d) for d in delays}
    grid = build_grid(cfg, delays, env_params, steps, learner.gamma, {}, "s")
    return BuildingExperiment(cfg, building, env_config, env, motion, learner, tracking, grid.runs, env_params,
                              grid.run_params, grid.l_max, n_slots, columns, sensors,
                              episode_train_spec(cfg, env, learner, env_config, n_slots), residual_base(cfg),
                              base_laws=base_laws)
