"""``env=building_yielding``: the learners on the benchmark's yielding 20-story frame, scored on its
ten cases beside the sample controller on the same frame.

The third face of :class:`~jaxrl_delay.run.structural_experiment.StructuralExperiment` (chosen by
the env config's type, :class:`~jaxrl_delay.run.config.YieldingEnvConf`): the plant is
:func:`~jaxrl_delay.physics.nonlinear_frame.benchmark_frame` in float32 inside the env of
:mod:`jaxrl_delay.envs.yielding`; the linear ``ohtori_20story`` preset is the design model of the
sample controller (the benchmark designs on the linear model and scores on the nonlinear one) and
gives the building's summary. Training plays a fresh synthetic Clough-Penzien draw every episode,
an abstention margin is chosen on synthetic validation draws (as ``env=building``'s), and at the
end every final policy (and each abstaining one with its margin) runs each of the benchmark's ten
cases (``env.records``: its own record files, zero-padded to t_f) whole, in float32, and is scored
by J1-J17 against the uncontrolled yielding frame in float64 (J7-J10 by
:func:`~jaxrl_delay.physics.criteria.nonlinear_criteria`). The reference row ``sample_lqg`` is
:mod:`jaxrl_delay.baselines.nonlinear_sample`'s closed loop in float64 with the benchmark's sensor
noise and 16-bit converters, its commands delayed by each run's delay. A residual
(``residual=sample_lqg``) corrects the same controller inside the env (without its quantisation);
one that never corrects a whole case is scored as that row, one that applies no force as the
uncontrolled frame (as ``env=building`` scores them).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..baselines import nonlinear_sample as ns
from ..envs import yielding
from ..physics import nonlinear_frame as nf
from ..physics.benchmark_model import TWENTY_STORY_DEVICES, TWENTY_STORY_HEIGHTS
from ..physics.presets import benchmark_building
from . import benchmark_criteria as bench
from .config import YIELDING_ENV_ID, Config, ConfigError, delay_line_steps, refuse_impossible_delays, require
from .contract import EvalSet, chosen_margins
from .episodes import synthetic_episode_params, validation_sampler
from . import structural_experiment
from .structural_experiment import BenchmarkFace, Checked, StructuralExperiment, validate_building_protocol

YIELDING_BUILDING = "ohtori_20story"


def _frame_run_parts(state, info):
    """What a history rollout keeps of a yielding step: the frame's outputs and the story forces."""
    return info["step_output"], info["story_force"]


class YieldingFace(BenchmarkFace):
    """``env=building_yielding`` (module docstring). It shares ``env=building``'s training-time
    evaluators, validation and abstention; its env, params, reference row and criteria are its own."""

    family = "building_yielding"

    def __init__(self):
        self.frame = None  # float32, built by check()

    def check(self, cfg: Config) -> Checked:
        building, env_config, learner, tracking, specs = validate_yielding(cfg)
        held_out = bench.load_columns(cfg.env.records_folder, specs)  # read before anything is built or compiled
        self.frame = nf.benchmark_frame(dtype=jnp.float32)
        return Checked(building, env_config, learner, tracking, held_out, None)

    def make_env(self, checked: Checked):
        return yielding.make_env(self.frame, checked.env_config)

    def make_params(self, checked: Checked, motion, delay_s: float, **base_law):
        return yielding.make_params(self.frame, motion, checked.env_config, delay_s, **base_law)

    def base_laws(self, checked: Checked, motion, delays) -> dict:
        """``{delay [s]: {"compensator": ...}}``: with ``residual=sample_lqg`` the sample controller
        (:func:`~jaxrl_delay.baselines.nonlinear_sample.sample_controller`), one for every delay."""
        if not checked.env_config.residual:
            return {}
        law = yielding.compensator_from_controller(ns.sample_controller(checked.env_config.control_dt),
                                                   checked.env_config)
        return {d: {"compensator": law} for d in delays}

    def describe(self, exp: StructuralExperiment) -> str:
        return (f"yielding frame of {exp.plant.name} (474 hinges, Newmark {float(self.frame.dt):g} s, float32; "
                f"{exp.env.n_devices} devices); {exp.env.n_sensors} sensors; {exp.n_slots} episodes of "
                f"{exp.env.episode_steps} steps on fresh synthetic motions; held out: "
                f"{', '.join(c.label for c in exp.held_out)}")

    def eval_sets(self, exp: StructuralExperiment, run_params) -> dict:
        return {exp.motion.name or "synthetic reference": EvalSet("training_reference", run_params.env, None)}

    def validation_scores(self, exp: StructuralExperiment, abstaining, params, candidates, run_params) -> dict:
        return bench.validation_scores(abstaining, params, candidates, exp.validation_windows(), run_params.env,
                                       len(exp.runs), residual=exp.env.residual, switch_off=yielding.without_base_law)

    def extra_results(self, exp: StructuralExperiment, params, calibration) -> dict:
        """The building's summary and its ``criteria`` (``env=building``'s layout): J1-J17 of every
        final greedy policy (and each abstaining one with its chosen margin: ``calibrated``) on every
        case, the uncontrolled frame's, and the ``sample_lqg`` row per delay."""
        learner = exp.train_spec.learner
        policies = {"final": (learner.greedy, params)}
        if calibration is not None:
            policies["calibrated"] = bench.calibrated_policy(learner.abstain, params, chosen_margins(calibration))
        return dict(building=yielding_summary(exp, self.frame), criteria=ten_case_criteria(exp, self.frame, policies),
                    motion=exp.motion.name, control_dt=exp.env_config.control_dt)


# ----------------------------------------------------------------------------- the ten cases


def _grounds(exp: StructuralExperiment) -> list[np.ndarray]:
    """Each held-out case's ground [m/s^2] at the frame's 0.005 s from t = 0 to its t_f (a benchmark
    file's case) or over the record, as the env's windows sample it (the reference row and the
    learners see the same samples)."""
    out, specs = [], bench.record_specs()
    for column in exp.held_out:
        t_f = specs[column.record].duration  # the benchmark's own files: the case's t_f, whole
        dt = exp.env_config.control_dt
        steps = bench.record_steps(column.motion, dt) if t_f is None else int(round(t_f / dt))
        config = dataclasses.replace(exp.env_config, episode_steps=steps)
        out.append(yielding.ground_history(yielding.windows_for(column.motion, config)))
    return out


def _by_length(grounds: list[np.ndarray]) -> dict[int, list[int]]:
    groups: dict[int, list[int]] = {}
    for i, g in enumerate(grounds):
        groups.setdefault(g.shape[0], []).append(i)
    return groups


def _t_f(ground: np.ndarray) -> float:
    return (ground.shape[0] - 1) * nf.DT


def _profile(response: nf.FrameResponse) -> list[float]:
    """The peak drift ratio [-] of each story, story 1 first."""
    return (np.abs(np.asarray(response.drift, np.float64)).max(axis=0) / np.asarray(TWENTY_STORY_HEIGHTS)).tolist()


def _json(values: dict) -> dict:
    return {k: (int(v) if k in ("J15", "J16", "J17") else float(v)) for k, v in values.items()}


def reference_runs(exp: StructuralExperiment, grounds: list[np.ndarray]) -> tuple[list, dict]:
    """``(uncontrolled responses per case, {delay [s]: [sample-controller ClosedLoopRun per case]})``,
    both in float64 (the benchmark's sensor noise with seed :data:`~jaxrl_delay.run.benchmark_criteria.EVAL_SEED`
    and its 16-bit converters)."""
    delays = {d: exp.env_config.delay_steps(d) for d in exp.env_params}
    uncontrolled: list = [None] * len(grounds)
    sample = {d: [None] * len(grounds) for d in delays}
    with jax.enable_x64(True):
        frame, cap = nf.benchmark_frame(), exp.env_config.max_iter
        controller = ns.sample_controller(exp.env_config.control_dt)
        for _, indices in _by_length(grounds).items():
            batch = np.stack([grounds[i] for i in indices])
            for i, unc in zip(indices, ns.uncontrolled_runs(frame, batch, max_iter=cap)):
                uncontrolled[i] = unc
            for d, steps in delays.items():
                for i, run in zip(indices, ns.sample_runs(frame, controller, batch, delay_steps=steps,
                                                          seed=bench.EVAL_SEED, max_iter=cap)):
                    sample[d][i] = run
    return uncontrolled, sample


def ten_case_criteria(exp: StructuralExperiment, frame32: nf.NonlinearFrame, policies: dict) -> dict:
    """``{"columns", "uncontrolled", block: [[J per case] per run], "baselines": {"sample_lqg": {delay:
    [J per case]}, ...}, "n_sensors", "drift_profile", "acting_fraction"}`` (:func:`bench.learner_criteria`'s
    layout) of ``policies`` (``{block: (policy(params_i, obs), params batched over runs)}``)."""
    grounds = _grounds(exp)
    uncontrolled, sample = reference_runs(exp, grounds)
    controller = ns.sample_controller(exp.env_config.control_dt)
    sensors = int(exp.env.n_sensors)
    base_rows = {str(d): [_json(ns.score_frame_run(r.response, r.story_force, unc, _t_f(g), controller.n_sensors,
                                                   controller.n_states))
                          for r, unc, g in zip(runs, uncontrolled, grounds)] for d, runs in sample.items()}
    out = {"columns": [{"record": c.record, "intensity": c.intensity, "label": c.label} for c in exp.held_out],
           bench.UNCONTROLLED: [_json(ns.score_frame_run(u, None, u, _t_f(g), 0)) for u, g in zip(uncontrolled, grounds)],
           "n_sensors": sensors, bench.DRIFT_PROFILE: {bench.UNCONTROLLED: [_profile(u) for u in uncontrolled]},
           "baselines": {bench.SAMPLE_LQG: base_rows, "n_sensors": {bench.SAMPLE_LQG: controller.n_sensors},
                         bench.DRIFT_PROFILE: {bench.SAMPLE_LQG: {str(d): [_profile(r.response) for r in runs]
                                                                  for d, runs in sample.items()}}}}
    batches = _case_batches(exp, frame32, grounds)
    for block, (policy, params) in policies.items():
        rows, profiles, acting = _policy_rows(exp, frame32, policy, params, grounds, batches, uncontrolled, sample,
                                              out)
        out[block], out[bench.DRIFT_PROFILE][block] = rows, profiles
        if block != "final":
            out.setdefault(bench.ACTING_FRACTION, {})[block] = acting
    return out


def _case_batches(exp, frame32, grounds) -> list:
    """Each case's env params batched over the runs (float32, each run's delay, the reference's
    scales: the policy must not see the test record's peaks), built once for every policy block."""
    n_runs = len(exp.runs)
    reference = next(iter(exp.env_params.values()))
    compensator = next(iter(exp.base_laws.values()), {}).get("compensator")
    delays = jnp.asarray([exp.env_config.delay_steps(r.delay) for r in exp.runs], jnp.int32)
    out = []
    for column, ground in zip(exp.held_out, grounds):
        config = dataclasses.replace(exp.env_config, episode_steps=(ground.shape[0] - 1) // yielding.SUBSTEPS)
        one = yielding.make_params(frame32, column.motion, config, 0.0, compensator=compensator).replace(
            sensor_scale=reference.sensor_scale, reward_scale=reference.reward_scale)
        if compensator is not None:
            one = one.replace(compensator=one.compensator.replace(noise_scale=reference.compensator.noise_scale))
        out.append(jax.tree.map(lambda x: jnp.broadcast_to(x, (n_runs,) + x.shape), one).replace(delay=delays))
    return out


def _policy_rows(exp, frame32, policy, policy_params, grounds, batches, uncontrolled, sample, scored) -> tuple:
    """``(J rows, drift profiles, acting fractions)``, each ``[[one per case] per run]``, of one policy
    block on every case, rolled out in the float32 env on :func:`_case_batches`' params (each case
    whole), against ``uncontrolled`` (float64 responses per case). ``sample``: the sample controller's
    runs per delay; ``scored``: :func:`ten_case_criteria`'s uncontrolled and ``sample_lqg`` rows and
    profiles, which a run that applies no force, or a residual that never corrects, is scored as."""
    n_runs = len(exp.runs)
    params = jax.tree.map(lambda x: np.asarray(x)[:n_runs], jax.device_get(policy_params))
    base_rows = scored["baselines"][bench.SAMPLE_LQG]
    rows, profiles, acting = ([[None] * len(grounds) for _ in range(n_runs)] for _ in range(3))
    for length, indices in _by_length(grounds).items():
        config = dataclasses.replace(exp.env_config, episode_steps=(length - 1) // yielding.SUBSTEPS)
        rollout = bench.make_history_rollout(yielding.make_env(frame32, config), policy, _frame_run_parts)
        for c in indices:
            (outputs, story), fractions, final = jax.device_get(rollout(params, batches[c]))
            ground0 = jnp.asarray(grounds[c][0], jnp.float32)
            first = nf.initial_state(frame32, ground0)
            for i, run in enumerate(exp.runs):
                if not np.any(story[i]):
                    values = scored[bench.UNCONTROLLED][c]
                    profile = scored[bench.DRIFT_PROFILE][bench.UNCONTROLLED][c]
                elif fractions[i] == 0 and exp.env.residual:
                    values = base_rows[str(run.delay)][c]
                    profile = _profile(sample[run.delay][c].response)
                else:
                    response = jax.device_get(nf.response_from(
                        frame32, first, ground0, jax.tree.map(lambda x: x[i], final.frame),
                        jax.tree.map(lambda x: x[i], outputs)))
                    values = _json(ns.score_frame_run(response, story[i], uncontrolled[c], _t_f(grounds[c]),
                                                      int(exp.env.n_sensors)))
                    profile = _profile(response)
                rows[i][c], profiles[i][c], acting[i][c] = values, profile, float(fractions[i])
    return rows, profiles, acting


def yielding_summary(exp: StructuralExperiment, frame32: nf.NonlinearFrame) -> dict:
    """What results.json keeps of the building (``env=building``'s keys; floors numbered from 1)."""
    b, c = exp.plant, exp.env_config
    return {
        "name": b.name, "plant": "yielding frame (474 plastic hinges, Newmark 0.005 s, float32)",
        "n_floors": b.n_floors, "n_devices": c.n_devices, "devices_per_story": list(c.devices_per_story),
        "force_caps": [float(c.force_cap)] * c.n_devices, "weight": float(b.weight),
        "frequencies_hz": np.asarray(b.natural_frequencies_hz[:3]).tolist(),
        "accelerometer_floors": [f + 1 for f in c.accelerometer_floors], "drift_stories": [],
        "observe_ground": c.observe_ground, "full_state": False, "noise_rms": c.noise_rms, "actuator_lag_s": None,
        "correction_scale": c.correction_scale, "n_sensors": int(exp.env.n_sensors),
        "reference_motion": exp.motion.name,
        "records": [{"record": col.record, "intensity": col.intensity, "pga": float(col.motion.pga)}
                    for col in exp.held_out],
    }


# ----------------------------------------------------------------------------- the config


def yielding_env_config(cfg: Config) -> yielding.YieldingEnvConfig:
    e = cfg.env
    require(e.control_dt == nf.OUTPUT_DT, "env.control_dt", e.control_dt,
            f"the yielding frame's control step is its {nf.OUTPUT_DT} s output step")
    floors = list(e.accelerometer_floors or ())
    for f in floors:
        require(isinstance(f, int) and not isinstance(f, bool) and 1 <= f <= nf.N_FLOORS, "env.accelerometer_floors",
                floors, f"floors are numbered 1..{nf.N_FLOORS} (1 = the first above the ground)")
    try:
        config = yielding.YieldingEnvConfig(
            episode_steps=e.episode_steps, d_max_steps=delay_line_steps(cfg),
            accelerometer_floors=tuple(f - 1 for f in floors), observe_ground=e.observe_ground, noise_rms=e.noise_rms,
            reward_weights=tuple(e.reward_weights), force_penalty=e.force_penalty, observe_pending=cfg.observe == "pending",
            force_cap=float(e.force_cap), max_iter=e.max_iter, residual=cfg.residual == "sample_lqg",
            correction_scale=e.correction_scale)
    except ValueError as err:
        raise ConfigError(str(err)) from None
    refuse_impossible_delays(config, cfg.grid.delays)
    return config


def validate_yielding(cfg: Config):
    """Every check of an env=building_yielding config that reads no file; returns ``(the linear
    preset, YieldingEnvConfig, the learner's config, TrackingConfig, record specs)``."""
    e = cfg.env
    require(e.id == YIELDING_ENV_ID, "env.id", e.id, f"env=building_yielding runs {YIELDING_ENV_ID}")
    require(e.building == YIELDING_BUILDING, "env.building", e.building,
            f"the yielding frame is the benchmark's 20-story ({YIELDING_BUILDING})")
    require(e.devices_per_story is None, "env.devices_per_story", e.devices_per_story,
            f"the yielding frame has the benchmark's devices ({list(TWENTY_STORY_DEVICES[:4])}..., 25): leave it null")
    for key, value, default in (("full_state", e.full_state, False), ("drift_stories", list(e.drift_stories), []),
                                ("actuator_lag_s", e.actuator_lag_s, None),
                                ("reward_criteria", str(e.reward_criteria), "peak")):
        require(value == default, f"env.{key}", value, f"the yielding env has no such option: leave it {default!r}")
    require(str(cfg.agent.learner) != "dqn", "agent.learner", str(cfg.agent.learner),
            "the frame takes one continuous force per device: use a continuous learner (agent=td3, sac, ...)")
    require(cfg.residual in ("none", "sample_lqg"), "residual", str(cfg.residual),
            "the yielding frame's residual corrects the benchmark's sample controller (sample_lqg)")
    require(cfg.observe in ("paper", "pending"), "observe", str(cfg.observe),
            "the yielding env observes its sensors (paper), optionally with the commands in flight (pending)")
    learner, tracking = validate_building_protocol(cfg, "env=building_yielding")
    env_config = yielding_env_config(cfg)
    require(env_config.episode_steps % learner.train_every == 0, "agent.train_every", learner.train_every,
            f"must divide env.episode_steps ({env_config.episode_steps})")
    try:
        synthetic_episode_params(cfg.ground_motion, env_config)
    except ValueError as err:
        raise ConfigError(f"env.control_dt: {err}") from None
    if cfg.abstain.margins:
        validation_sampler(env_config)
    return benchmark_building(YIELDING_BUILDING), env_config, learner, tracking, bench.columns_spec(e)


def build(cfg: Config) -> StructuralExperiment:
    """Validate ``cfg``, read its held-out cases and build every run on the yielding frame."""
    return structural_experiment.build(cfg, YieldingFace())


def check_records(cfg: Config) -> None:
    """Check that every record ``cfg`` needs exists (``env.records``), naming the key."""
    YieldingFace().check_records(cfg)
