"""The structural-plant family: ``env=structural`` (the paper's SDOF frame or shear building) and
``env=building`` (a benchmark building), delays in seconds, one earthquake episode per slot.

Both faces share one experiment (:class:`StructuralExperiment`) and one builder (:func:`build`):
the plant, the training motion (``ground_motion``: a record, or a fresh synthetic Clough-Penzien
draw every episode), the env (:mod:`jaxrl_delay.envs.structural`), a residual's base law per delay,
the filtered method's filter (:func:`jaxrl_delay.envs.response_filter.build_filter`), the grid
(:func:`jaxrl_delay.run.contract.build_grid`) and the train spec. What differs is chosen once, by
the type of the env config, as a :class:`Face`:

- :class:`PaperFace` (``env=structural``): peak responses of the monitored floor; the greedy
  policies are scored on the training record and on every held-out record of ``eval.records``
  (held-out records keep the training normalisers: the policy must not see the test record's
  peaks), beside the uncontrolled structure, the LQR with and without its delay predictor
  (``eval.lqr``) and, with ``eval.bounds``, the clairvoyant bound and the tuned LQR; a residual
  corrects the tuned LQR; an abstention margin is chosen by the mean peak-displacement improvement
  on synthetic validation draws.
- :class:`BenchmarkFace` (``env=building``): training on synthetic draws only; the benchmark
  records (``env.records`` x ``env.intensities``) are held out and scored at the end by the
  criteria J1-J16 beside the uncontrolled building, the LQG on the env's sensors, the full-state
  LQR and, with ``eval.bounds``, the hindsight LQR (:mod:`jaxrl_delay.run.benchmark_criteria`);
  a residual corrects that LQG, or with ``residual=sample_lqg`` the benchmark's sample controller
  (on the 20-story layout: the ``sample_lqg`` row's controller, the same at every delay, its command
  delayed like any other); an abstention margin is chosen by 100 (1 - max(J1, J2)) on
  synthetic validation draws.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..baselines import lqg as lqr
from ..data import RecordNotFound, locate
from ..baselines.bounds import clairvoyant_bound, score_lqr, tuned_lqr
from ..baselines.sample_lqg import design_sample_lqg, modal_design_model
from ..envs.response_filter import FilterWeights, build_filter
from ..envs.structural import (BuildingEnvConfig, Env, EnvConfig, EnvParams, make_env, make_params,
                               sample_law_from_controller)
from ..learn.trainer import RunParams, TrainSpec, pad_runs
from ..physics.benchmark_model import TWENTY_STORY_DEVICES, model_from_plant
from ..physics.ground_motion import GroundMotion
from ..physics.plant import Plant, sdof, sdof_from_period, shear_building
from ..physics.presets import BENCHMARK_BUILDINGS, benchmark_building, preset
from ..physics.sensors import Sensors
from . import benchmark_criteria as bench
from . import evaluate
from .config import (BUILDING_ENV_ID, BuildingEnvConf, Config, ConfigError, budget_slots, delay_line_steps,
                     refuse_impossible_delays, require, residual_base, validate_common, validate_seeds)
from .config import validate as validate_structural
from .contract import EvalSet, Run, build_grid, chosen_margins
from .episodes import (build_motion, check_validation_sampling, episode_train_spec, read_record,
                       synthetic_episode_params, validation_sampler, validation_windows)
from .records import check_file
from .tracking import TrackingConfig

# The tuned LQR's two force models: the env's discrete levels (nearest level to the LQR force) and a
# continuous force clipped to the cap (what a continuous learner commands).
TUNED_LQR_FORCES = {"lqr_tuned": "levels", "lqr_tuned_continuous": "continuous"}


@dataclasses.dataclass
class StructuralExperiment:
    """Everything one structural-plant program trains and evaluates (built by :func:`build`)."""

    cfg: Config
    face: "Face"  # what the paper's and the benchmark's experiments do differently
    plant: Plant
    motion: GroundMotion  # the training record, or the synthetic reference draw
    env_config: EnvConfig | BuildingEnvConfig
    agent: Any  # the learner's config (DQNConfig, TD3Config, SACConfig, ...)
    tracking: TrackingConfig
    env: Env
    runs: list[Run]
    env_params: dict[float, EnvParams]  # per delay, on the training motion
    filters: dict[float, FilterWeights]  # per delay (the filtered method's probe)
    run_params: RunParams  # stacked over runs
    l_max: int
    n_slots: int  # episodes per run
    train_spec: TrainSpec
    residual_base: str | None
    held_out: list[bench.Column]  # the held-out records, read (and checked) before any compile
    sensors: Sensors | None = None  # the env's sensors as the LQG measures them (benchmark face)
    base_laws: dict = dataclasses.field(default_factory=dict)  # {delay [s]: make_params' base-law keywords}

    delay_unit = "s"
    slot_name = "episode"  # what one slot of the schedules is

    @property
    def family(self) -> str:
        return self.face.family

    @property
    def eval_keys(self) -> tuple[str, ...]:
        return self.face.eval_keys

    @property
    def selection(self) -> tuple[str, bool]:
        return self.face.selection

    @property
    def env_id(self) -> str:
        return self.cfg.env.id

    @property
    def slot_steps(self) -> int:
        return self.env.episode_steps

    def validation_windows(self):
        """The abstention's validation draws (``abstain.validation_motions`` x ``validation_intensities``)."""
        abstain = self.cfg.abstain
        return validation_windows(self.cfg.ground_motion, self.env_config, abstain.validation_motions,
                                  tuple(abstain.validation_intensities))

    def describe(self) -> str:
        return self.face.describe(self)

    def make_evaluators(self, greedy):
        return self.face.make_evaluators(self, greedy)

    def make_abstaining_evaluator(self):
        return self.face.make_abstaining_evaluator(self)

    def eval_sets(self, run_params) -> dict:
        return self.face.eval_sets(self, run_params)

    def reference_rows(self, eval_sets: dict) -> dict:
        return self.face.reference_rows(self, eval_sets)

    def validation_scores(self, abstaining, params, candidates, run_params) -> dict:
        return self.face.validation_scores(self, abstaining, params, candidates, run_params)

    def extra_results(self, params, calibration) -> dict:
        return self.face.extra_results(self, params, calibration)

    def figure_data(self, params, run_params, history) -> dict | None:
        return self.face.figure_data(self, params, run_params, history)


class Checked(NamedTuple):
    """A face's validated host objects, and its held-out records (read before any compile)."""

    plant: Plant
    env_config: EnvConfig | BuildingEnvConfig
    agent: Any
    tracking: TrackingConfig
    held_out: list[bench.Column]
    sensors: Sensors | None


class Face:
    """What one face of the structural plant does its own way (the stages of
    :class:`jaxrl_delay.run.contract.Experiment`, each given the experiment)."""

    family: str  # results.json's "kind"
    eval_keys: tuple[str, ...]
    selection: tuple[str, bool]  # best of training: (metric, higher is better)

    def check(self, cfg: Config) -> Checked:
        """Validate ``cfg``, build the plant and read the held-out records; raises naming the key."""

    def base_laws(self, checked: Checked, motion: GroundMotion, delays) -> dict:
        """``{delay [s]: make_params' keywords}`` of the base law a residual corrects (or none)."""

    def make_env(self, checked: Checked):
        """The static env of the checked config (the linear faces': :func:`jaxrl_delay.envs.structural.make_env`)."""
        return make_env(checked.plant, checked.env_config)

    def make_params(self, checked: Checked, motion: GroundMotion, delay_s: float, **base_law):
        """One delay's env params on ``motion`` with the base law's keywords (:meth:`base_laws`)."""
        return make_params(checked.plant, motion, checked.env_config, delay_s, **base_law)

    def check_records(self, cfg: Config) -> None:
        """Raise RecordNotFound naming the key of the first record ``cfg`` needs that is missing:
        ``ground_motion.source`` (a file, not ``default`` or ``synthetic``), then the held-out ones."""
        if str(cfg.ground_motion.source).strip() not in ("default", "synthetic"):
            check_file("ground_motion.source", cfg.ground_motion.source)


class PaperFace(Face):
    """``env=structural``: the paper's peak responses, LQR rows and bounds (see the module docstring)."""

    family = "structural"
    eval_keys = ("peak_displacement", "peak_velocity", "peak_absolute_acceleration", "peak_relative_acceleration",
                 "peak_force", "mean_reward")
    selection = ("peak_displacement", False)  # best of training: the lowest peak displacement

    def check(self, cfg: Config) -> Checked:
        env_config, agent, tracking = validate_structural(cfg)
        plant = build_structure(cfg.structure)
        held_out = [bench.Column(name, 1.0, m) for name, m in load_eval_motions(cfg.eval.records).items()]
        return Checked(plant, env_config, agent, tracking, held_out, None)

    def check_records(self, cfg: Config) -> None:
        super().check_records(cfg)
        for i, source in enumerate(cfg.eval.records or ()):
            check_file(f"eval.records[{i}]", source)

    def base_laws(self, checked: Checked, motion: GroundMotion, delays) -> dict:
        if not checked.env_config.residual:
            return {}
        gains = residual_base_gains(checked.plant, motion, checked.env_config, delays)
        return {d: {"base_gain": g} for d, g in gains.items()}

    def describe(self, exp: StructuralExperiment) -> str:
        return (f"structure {exp.plant.name} (T1 = {exp.plant.periods[0]:.3f} s, zeta1 = "
                f"{exp.plant.damping_ratios[0]:.3f}); motion '{exp.motion.name}'; {exp.n_slots} episodes of "
                f"{exp.env.episode_steps} steps; filter length L_max = {exp.l_max}")

    def make_evaluators(self, exp: StructuralExperiment, greedy):
        """``(during, final)``: ``fn(params, env_batch, index) -> metrics (runs,)`` of the greedy
        policies (``greedy(params, obs)``, the learner's) on a record (deterministic: ``index``, the
        evaluation's number, is not needed)."""
        metrics_fn, _ = evaluate.make_evaluator(exp.env, greedy)
        fn = lambda params, env, index=None: metrics_fn(params, env)  # noqa: E731
        return fn, fn

    def make_abstaining_evaluator(self, exp: StructuralExperiment):
        learner = exp.train_spec.learner
        if getattr(learner, "idle_action", 0) is None:  # DQN on an env that names no idle action
            learner = dataclasses.replace(learner, idle_action=zero_force_action(exp))
        return evaluate.make_abstaining_evaluator(exp.env, learner.abstain)

    def eval_sets(self, exp: StructuralExperiment, run_params) -> dict:
        """The training record (in-sample, or the synthetic reference draw), then each held-out
        record, scored with the training normalisers."""
        protocol = "in_sample" if exp.train_spec.episode_params is None else "training_reference"
        out = {training_record_name(exp): EvalSet(protocol, run_params.env, exp.env_params)}
        for column in exp.held_out:
            per_delay = {d: make_params(exp.plant, column.motion, exp.env_config, d).replace(
                sensor_scale=p.sensor_scale, reward_scale=p.reward_scale, base_gain=p.base_gain)
                for d, p in exp.env_params.items()}
            stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *[per_delay[r.delay_s] for r in exp.runs])
            out[column.record] = EvalSet("held_out", pad_runs(stacked, run_params.seed.shape[0])[0], per_delay)
        return out

    def reference_rows(self, exp: StructuralExperiment, eval_sets: dict) -> dict:
        """``{record: {"uncontrolled": metrics, "lqr": {delay: metrics}, "lqr_no_predictor": ...,
        "bounds": ...}}``: the LQR rows with ``eval.lqr``, the bounds with ``eval.bounds``
        (:func:`experiment_bounds`)."""
        out = {record: {"uncontrolled": evaluate.uncontrolled_metrics(exp.env, next(iter(s.per_delay.values())))}
               for record, s in eval_sets.items()}
        if exp.cfg.eval.lqr:
            for record, rows in lqr_rows(exp, eval_sets).items():
                out[record].update(rows)
        if exp.cfg.eval.bounds:
            for record, block in experiment_bounds(exp, list(eval_sets)).items():
                out[record]["bounds"] = block
        return out

    def validation_scores(self, exp: StructuralExperiment, abstaining, params, candidates, run_params) -> dict:
        """``{"validation_improvement": (runs, candidates)}``: each candidate's mean peak-displacement
        improvement [%] over the structure's uncontrolled peak on the validation windows. Never acting
        (the first) is 0, but in a residual env, where it leaves the base law acting, it is scored as
        every margin is."""
        n, padded = len(exp.runs), run_params.seed.shape[0]
        windows = exp.validation_windows()
        reference = next(iter(exp.env_params.values()))
        scores = np.zeros((n, len(candidates)))
        first = 0 if exp.env_config.residual else 1
        for w in windows:
            unc = evaluate.uncontrolled_metrics(exp.env, reference.replace(ground_windows=w))["peak_displacement"]
            env_batch = run_params.env.replace(ground_windows=jnp.broadcast_to(
                w, (padded,) + w.shape).astype(reference.ground_windows.dtype))
            for c, margin in enumerate(candidates[first:], start=first):
                peak = np.asarray(abstaining(params, jnp.full((padded,), margin, jnp.float32),
                                             env_batch)["peak_displacement"])[:n]
                scores[:, c] += 100.0 * (1.0 - peak / unc) / len(windows)
        return {"validation_improvement": scores}

    def extra_results(self, exp: StructuralExperiment, params, calibration) -> dict:
        out = dict(structure=exp.plant.name, motion=exp.motion.name, acceleration=exp.cfg.env.acceleration,
                   control_dt=exp.env_config.control_dt)
        if exp.env_config.residual:  # the base law each delay's action corrects [N per m, N per m/s]
            out["residual_base_gains"] = {str(d): np.asarray(p.base_gain).tolist() for d, p in exp.env_params.items()}
        return out

    def figure_data(self, exp: StructuralExperiment, params, run_params, history) -> dict:
        """The monitored floor's displacement [m] at every control step under each final greedy
        policy on the training record, beside the uncontrolled one."""
        hist = evaluate.make_evaluator(exp.env, exp.train_spec.learner.greedy)[1](params, run_params.env)
        monitored = exp.plant.monitored
        uncontrolled = evaluate.uncontrolled_history(exp.env, next(iter(exp.env_params.values())))
        return dict(mean_reward=np.asarray(history["mean_reward"]),
                    displacement=np.asarray(hist["displacement"])[:len(exp.runs), :, monitored],
                    uncontrolled_displacement=uncontrolled["displacement"][:, monitored],
                    time=np.arange(1, exp.env.episode_steps + 1) * exp.env_config.control_dt)


def training_record_name(exp: StructuralExperiment) -> str:
    """The training record's key in ``results["evaluations"]`` (always the first)."""
    return exp.motion.name or "training motion"


def zero_force_action(exp: StructuralExperiment) -> int:
    """The action whose force level is closest to zero: what an abstaining policy does instead."""
    return int(np.argmin(np.abs(exp.env_config.levels)))


class BenchmarkFace(Face):
    """``env=building``: the benchmark's criteria on held-out records (see the module docstring)."""

    family = "building"
    eval_keys = bench.EVAL_KEYS
    selection = ("peak_drift_ratio", False)  # best of training: the lowest peak drift ratio on the reference

    def check(self, cfg: Config) -> Checked:
        building, env_config, learner, tracking, _, specs = validate_building(cfg)
        held_out = bench.load_columns(cfg.env.records_folder, specs)  # read before anything is built or compiled
        try:
            synthetic_episode_params(cfg.ground_motion, env_config)
        except ValueError as err:
            raise ConfigError(f"env.control_dt: {err}") from None
        return Checked(building, env_config, learner, tracking, held_out, bench.env_sensors(env_config, building))

    def check_records(self, cfg: Config) -> None:
        """Also ``env.records``, each looked up by file name (or in ``env.records_folder`` when set)."""
        super().check_records(cfg)
        specs = bench.record_specs()
        for label in cfg.env.records:
            if label in specs:  # an unknown label is the config check's to name
                try:
                    locate(specs[label].filename, cfg.env.records_folder, label)
                except RecordNotFound as err:
                    raise RecordNotFound(f"env.records: {err}") from None

    def base_laws(self, checked: Checked, motion: GroundMotion, delays) -> dict:
        """The LQG on the env's sensors per delay, for a residual to correct or (``observe_predicted``)
        for its filter to estimate and predict (:func:`jaxrl_delay.run.benchmark_criteria.residual_base_laws`);
        with ``residual=sample_lqg`` the sample controller, one for every delay (:func:`sample_base_law`)."""
        config = checked.env_config
        out = {d: {} for d in delays}
        if config.runs_lqg:
            for d, law in bench.residual_base_laws(checked.plant, checked.sensors, config, delays).items():
                out[d]["base_law"] = law
        if config.runs_sample:
            law = sample_base_law(checked.plant, motion, config)
            for d in delays:
                out[d]["sample_law"] = law
        return {d: kw for d, kw in out.items() if kw}

    def describe(self, exp: StructuralExperiment) -> str:
        b = exp.plant
        return (f"building {b.name} ({b.n_floors} floors, f1 = {b.natural_frequencies_hz[0]:.3g} Hz, "
                f"{b.n_devices} devices); {exp.env.n_sensors} sensors; {exp.n_slots} episodes of "
                f"{exp.env.episode_steps} steps on fresh synthetic motions; held out: "
                f"{', '.join(c.label for c in exp.held_out)}")

    def make_evaluators(self, exp: StructuralExperiment, greedy):
        """``(during, final)``: ``fn(params, env_batch, index) -> {key: (runs,)}`` of the greedy
        policies over one episode of the reference motion (deterministic but for the env's noise,
        drawn from keys every run shares)."""
        fn = bench.make_peak_evaluator(exp.env, greedy)
        evaluate_ = lambda params, env, index=None: fn(params, env)  # noqa: E731
        return evaluate_, evaluate_

    def make_abstaining_evaluator(self, exp: StructuralExperiment):
        return bench.make_abstaining_evaluator(exp.env, exp.train_spec.learner.abstain)

    def eval_sets(self, exp: StructuralExperiment, run_params) -> dict:
        """The synthetic reference draw only: the held-out records are scored by :meth:`extra_results`."""
        return {exp.motion.name or "synthetic reference": EvalSet("training_reference", run_params.env, None)}

    def reference_rows(self, exp: StructuralExperiment, eval_sets) -> dict:
        return {}  # the model-based rows are criteria on the held-out records (extra_results)

    def validation_scores(self, exp: StructuralExperiment, abstaining, params, candidates, run_params) -> dict:
        return bench.validation_scores(abstaining, params, candidates, exp.validation_windows(), run_params.env,
                                       len(exp.runs), residual=exp.env.residual)

    def extra_results(self, exp: StructuralExperiment, params, calibration) -> dict:
        """The building's summary and its ``criteria``: the J criteria of every final greedy policy on
        every held-out record x intensity (with a ``calibration`` block, also of each abstaining with its
        chosen margin: ``calibrated``), the uncontrolled building's, and the LQG and full-state LQR rows
        per delay."""
        learner = exp.train_spec.learner
        policies = {"final": (learner.greedy, params)}
        if calibration is not None:
            policies["calibrated"] = bench.calibrated_policy(learner.abstain, params, chosen_margins(calibration))
        baselines = bench.baseline_responses(exp)  # a residual's switched-off correction is its base law's row
        base = baselines[bench.SAMPLE_LQG if exp.env_config.runs_sample else bench.LQG]
        criteria = bench.learner_criteria(exp, policies, len(exp.runs), base=base)
        criteria["baselines"] = bench.baseline_criteria(exp, baselines)
        return dict(building=building_summary(exp), criteria=criteria, motion=exp.motion.name,
                    control_dt=exp.env_config.control_dt)

    def figure_data(self, exp: StructuralExperiment, params, run_params, history) -> None:
        return None  # the peak drift profile is drawn from results.json alone


def building_summary(exp: StructuralExperiment) -> dict:
    """What results.json keeps of the building and its sensors (floors numbered from 1)."""
    b, c = exp.plant, exp.env_config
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
        "n_sensors": int(exp.env.n_sensors), "reference_motion": exp.motion.name,
        "records": [{"record": col.record, "intensity": col.intensity, "pga": float(col.motion.pga)}
                    for col in exp.held_out],
    }


def face_of(cfg: Config) -> Face:
    """The face of ``cfg``'s env config type: the benchmark's for a building's, else the paper's."""
    return BenchmarkFace() if isinstance(cfg.env, BuildingEnvConf) else PaperFace()


def check_records(cfg: Config) -> None:
    """Check that every record ``cfg`` needs exists (its face's :meth:`Face.check_records`)."""
    face_of(cfg).check_records(cfg)


def build(cfg: Config, face: Face | None = None) -> StructuralExperiment:
    """Validate ``cfg``, read its held-out records and build every run (``face``: default
    :func:`face_of`); raises ConfigError/ValueError naming the key."""
    face = face_of(cfg) if face is None else face
    checked = face.check(cfg)
    plant, env_config = checked.plant, checked.env_config
    motion = build_motion(cfg.ground_motion)
    env = face.make_env(checked)
    delays = [float(d) for d in cfg.grid.delays]
    base_laws = face.base_laws(checked, motion, delays)
    env_params = {d: face.make_params(checked, motion, d, **base_laws.get(d, {})) for d in delays}
    filters = {}
    if "filtered" in cfg.methods.names:
        for d in delays:
            filters[d] = build_filter(env, env_params[d], threshold=cfg.target.filter_threshold,
                                      interpolation=cfg.target.filter_interpolation)
    if cfg.abstain.margins:
        check_validation_sampling(env_config, env_params[delays[0]])
    steps = {d: env_config.delay_steps(d) for d in delays}
    grid = build_grid(cfg, delays, env_params, steps, checked.agent.gamma, filters, "s")
    n_slots = budget_slots(cfg, env_config.episode_steps)
    return StructuralExperiment(cfg, face, plant, motion, env_config, checked.agent, checked.tracking, env, grid.runs,
                                env_params, filters, grid.run_params, grid.l_max, n_slots,
                                episode_train_spec(cfg, env, checked.agent, env_config, n_slots), residual_base(cfg),
                                checked.held_out, checked.sensors, base_laws)


def build_structure(conf) -> Plant:
    if conf.preset is not None:
        return preset(conf.preset)
    if conf.floor_masses is not None:
        if conf.story_stiffnesses is None:
            raise ValueError("structure.story_stiffnesses: required with structure.floor_masses")
        return shear_building(
            list(conf.floor_masses),
            list(conf.story_stiffnesses),
            damping_ratio=conf.damping_ratio if conf.damping_ratio is not None else 0.02,
            damping=conf.building_damping,
            actuator_floor=conf.actuator_floor,
            name="custom_building",
        )
    if conf.mass is None:
        raise ValueError("structure.preset: null needs structure.mass (SDOF) or structure.floor_masses")
    if conf.period is not None:
        if conf.damping_ratio is None:
            raise ValueError("structure.damping_ratio: required with structure.period")
        return sdof_from_period(conf.mass, conf.period, conf.damping_ratio, name="custom_sdof")
    if conf.stiffness is None or conf.damping is None:
        raise ValueError("structure.stiffness and structure.damping: required for a custom SDOF without period")
    return sdof(conf.mass, conf.stiffness, conf.damping, name="custom_sdof")


def load_eval_motions(paths) -> dict[str, GroundMotion]:
    motions = {}
    for i, p in enumerate(paths):
        motion = read_record(f"eval.records[{i}]", p)
        motions[motion.name or Path(p).stem] = motion
    return motions


def residual_base_gains(structure: Plant, motion: GroundMotion, env_config: EnvConfig, delays) -> dict:
    """``{delay [s]: (2n,) gain}``: a residual env's base law per delay, the tuned LQR's
    (:func:`jaxrl_delay.baselines.bounds.tuned_lqr` with a continuous, clipped force: the LQR on
    the exact predictor's state, its force price tuned on ``motion``, the training record, as the
    ``lqr_tuned_continuous`` rows are). Where doing nothing wins the tuning, the gain is zero and the
    learner acts alone."""
    plain = dataclasses.replace(env_config, action="discrete", residual=False)  # the tuning's own rollouts
    out = {}
    for d in delays:
        tuned = tuned_lqr(structure, motion, delay_s=d, env_config=plain, force="continuous")
        out[d] = np.zeros(2 * structure.n_dof) if tuned.gain is None else np.asarray(tuned.gain, np.float64)
    return out


def lqr_rows(exp: StructuralExperiment, eval_sets: dict) -> dict:
    """``{record: {"lqr": {delay: metrics}, "lqr_no_predictor": ...}}``: the LQR (``eval.lqr_r_weight``)
    with and without its delay predictor."""
    # The LQR commands what the env's actions can: a force level (discrete) or a clipped force (continuous).
    force = "continuous" if exp.env.action_dim else "levels"
    controller = lqr.make_lqr(exp.plant, exp.env_config, r_weight=exp.cfg.eval.lqr_r_weight, force=force)
    out = {}
    for record, s in eval_sets.items():
        for key, predictor in (("lqr", True), ("lqr_no_predictor", False)):
            rows = {}
            for d, p in s.per_delay.items():
                hist = lqr.lqr_policy_rollout(exp.env, p, controller, predictor=predictor)
                m = evaluate.history_metrics({k: jnp.asarray(v) for k, v in hist.items()}, p.monitored)
                rows[str(d)] = {k: float(v) for k, v in m.items()}
            out.setdefault(record, {})[key] = rows
    return out


def experiment_bounds(exp: StructuralExperiment, record_names: list[str]) -> dict:
    """``{record: {delay: {"clairvoyant": ..., "lqr_tuned": ..., "lqr_tuned_continuous": ...}}}`` on the
    peak displacement.

    The clairvoyant bound knows the record in advance (the best force plan for it, zero before
    the delay, within the cap): no causal controller can beat it. The tuned LQR is a strong causal
    baseline, not a bound: the LQR with the exact predictor, its force price tuned per delay on the
    training record (never below doing nothing there) and scored with that price on every record;
    ``lqr_tuned`` commands the nearest force level, ``lqr_tuned_continuous`` the LQR force clipped to
    the cap (:data:`TUNED_LQR_FORCES`).
    """
    cfg = exp.env_config
    force_max = float(np.abs(cfg.levels).max())
    kw = dict(control_dt=cfg.control_dt, episode_steps=cfg.episode_steps, interpolation=cfg.ground_interpolation)
    motions = {record_names[0]: exp.motion, **{c.record: c.motion for c in exp.held_out}}
    out = {record: {} for record in record_names}
    levels_cfg = dataclasses.replace(cfg, action="discrete", residual=False)  # the bounds' own rollouts index levels
    for d in exp.env_params:
        tuned = {name: tuned_lqr(exp.plant, exp.motion, delay_s=d, env_config=levels_cfg, force=force)
                 for name, force in TUNED_LQR_FORCES.items()}
        for record, motion in motions.items():
            plan = clairvoyant_bound(exp.plant, motion, delay_s=d, force_max=force_max, **kw)
            out[record][str(d)] = {
                "uncontrolled_peak_displacement": plan.uncontrolled_peak,
                "clairvoyant": {"peak_displacement": plan.peak_displacement, "gap": plan.gap,
                                "pre_arrival_peak": plan.pre_arrival_peak},
            }
            for name, force in TUNED_LQR_FORCES.items():
                chosen = tuned[name]
                score = chosen if motion is exp.motion else score_lqr(
                    exp.plant, motion, delay_s=d, r_weight=chosen.r_weight, env_config=levels_cfg, force=force)
                out[record][str(d)][name] = {"peak_displacement": score.peak_displacement,
                                             "peak_force": score.peak_force, "r_weight": chosen.r_weight,
                                             "tuned_on": record_names[0]}
    return out


def _floor_indices(key: str, numbers, n: int, what: str) -> tuple[int, ...]:
    numbers = list(numbers)
    for f in numbers:
        require(isinstance(f, int) and not isinstance(f, bool) and 1 <= f <= n, key, numbers,
                f"{what} are numbered 1..{n} in this {n}-story building (1 = the first above the ground)")
    require(len(set(numbers)) == len(numbers), key, numbers, "has repeats")
    return tuple(f - 1 for f in numbers)


def benchmark_plant(e) -> Plant:
    require(e.building in BENCHMARK_BUILDINGS, "env.building", e.building, f"must be one of {list(BENCHMARK_BUILDINGS)}")
    require(e.force_cap > 0, "env.force_cap", e.force_cap, "must be a positive force [N]")
    try:
        return benchmark_building(e.building, None if e.devices_per_story is None else list(e.devices_per_story),
                                  force_cap=float(e.force_cap))
    except ValueError as err:
        raise ConfigError(f"env.devices_per_story: {err}, got {e.devices_per_story!r}") from None


def check_sample_layout(building: Plant) -> None:
    """Refuse ``residual=sample_lqg`` on a plant without the sample controller's layout (20 floors,
    devices per story 4, 2, 2, then 1), naming ``residual`` and the plant."""
    if bench.has_twenty_story_layout(building):
        return
    try:
        counts = model_from_plant(building).devices_per_story  # story heights, one cap for all devices
    except ValueError as err:
        raise ConfigError(f"residual: sample_lqg needs story devices of one cap and story heights: {err}") from None
    raise ConfigError(
        f"residual: the benchmark's sample controller is designed for the 20-story layout (20 floors, devices per "
        f"story {list(TWENTY_STORY_DEVICES[:4])}..., 25 in all); plant {building.name!r} has {building.n_floors} "
        f"floors and devices per story {list(counts)}, got 'sample_lqg'")


def sample_base_law(building: Plant, motion: GroundMotion, config: BuildingEnvConfig) -> dict:
    """The benchmark's sample controller (:func:`jaxrl_delay.baselines.sample_lqg.design_sample_lqg`)
    as the ``sample_lqg`` row designs it (on the plant's first
    :data:`~jaxrl_delay.run.benchmark_criteria.SAMPLE_LQG_MODES` modes, without delay, at the env's
    step), as the env's :class:`~jaxrl_delay.envs.structural.SampleLaw` arrays (noise scales from
    ``motion``)."""
    design_model = modal_design_model(model_from_plant(building), bench.SAMPLE_LQG_MODES)
    controller = design_sample_lqg(design_model, config.control_dt)
    return sample_law_from_controller(controller, building, motion, config)


def building_env_config(cfg: Config, building: Plant) -> BuildingEnvConfig:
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
            reward_weights=tuple(e.reward_weights), reward_criteria=str(e.reward_criteria),
            force_penalty=e.force_penalty, correction_scale=e.correction_scale,
            observe_pending=cfg.observe == "pending", observe_predicted=cfg.observe == "predicted",
            residual=cfg.residual != "none", residual_base="sample_lqg" if cfg.residual == "sample_lqg" else "lqg")
    except ValueError as err:
        raise ConfigError(str(err)) from None
    refuse_impossible_delays(config, cfg.grid.delays)
    return config


def validate_building_protocol(cfg: Config, face: str):
    """The checks every building face shares (``face``: its name in the messages): synthetic training
    motions, the held-out records of env.records, no filtered method, the seeds and delays, and
    the learner's and tracking's (:func:`~jaxrl_delay.run.config.validate_common`); returns the
    learner's config and the TrackingConfig."""
    require("filtered" not in cfg.methods.names, "methods.names", [str(m) for m in cfg.methods.names],
            "the filtered method's response filter is probed on env=structural only")
    require(cfg.ground_motion.source == "synthetic", "ground_motion.source", cfg.ground_motion.source,
            f"{face} trains on fresh synthetic motions (ground_motion=synthetic); "
            "the benchmark records (env.records) are held out")
    require(not cfg.eval.records, "eval.records", list(cfg.eval.records),
            f"{face} scores the benchmark records of env.records")
    validate_seeds(cfg.grid)
    for d in cfg.grid.delays:
        require(d >= 0, "grid.delays", d, "delays must be non-negative (seconds)")
    return validate_common(cfg)


def validate_building(cfg: Config):
    """Every check of an env=building config that reads no file; returns ``(building,
    BuildingEnvConfig, the learner's config, TrackingConfig, budget in episodes, record specs)``."""
    e, agent = cfg.env, cfg.agent
    require(e.id == BUILDING_ENV_ID, "env.id", e.id, f"env=building runs {BUILDING_ENV_ID}")
    require(str(agent.learner) != "dqn", "agent.learner", str(agent.learner),
            "a building takes one continuous force per device: use a continuous learner (agent=td3, sac, ...)")
    require(cfg.residual in ("none", "lqg", "sample_lqg"), "residual", str(cfg.residual),
            "a building's residual corrects the project's LQG (lqg) or the benchmark's sample controller "
            "(sample_lqg); lqr_tuned is env=structural's")
    learner, tracking = validate_building_protocol(cfg, "env=building")
    building = benchmark_plant(e)
    if cfg.residual == "sample_lqg":
        check_sample_layout(building)
    env_config = building_env_config(cfg, building)
    require(env_config.episode_steps % learner.train_every == 0, "agent.train_every", learner.train_every,
            f"must divide env.episode_steps ({env_config.episode_steps})")
    try:
        make_env(building, env_config)
    except ValueError as err:
        raise ConfigError(str(err)) from None
    if cfg.abstain.margins:
        validation_sampler(env_config)
    return building, env_config, learner, tracking, budget_slots(cfg, env_config.episode_steps), bench.columns_spec(e)
