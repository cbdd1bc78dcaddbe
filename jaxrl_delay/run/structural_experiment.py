"""``env=structural``: the SDOF frame or shear building under an earthquake, delays in seconds.

Every (method, delay, seed) of ``grid`` is one run (:func:`jaxrl_delay.run.contract.build_grid`);
the filtered method's filter is probed through each delay (:func:`build_filter`). The final
evaluation scores the greedy policies on the training record and on every held-out record of
``eval.records`` (held-out records keep the training normalisers: the policy must not see the test
record's peaks). Beside them stand the uncontrolled structure, the LQR with and without its delay
predictor (``eval.lqr``) and, with ``eval.bounds``, the clairvoyant bound and the tuned LQR
(:meth:`StructuralExperiment.reference_rows`). An abstention margin is chosen by the mean
peak-displacement improvement on synthetic validation draws (:meth:`~StructuralExperiment.validation_scores`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..baselines import lqg as lqr
from ..baselines.bounds import clairvoyant_bound, score_lqr, tuned_lqr
from ..envs.response_filter import FilterWeights, build_filter
from ..envs.structural import Env, EnvConfig, EnvParams, make_env, make_params
from ..learn.trainer import RunParams, TrainSpec, pad_runs
from ..physics.ground_motion import GroundMotion
from ..physics.plant import Plant as Structure
from ..physics.plant import sdof, sdof_from_period, shear_building
from ..physics.presets import preset
from . import evaluate
from .config import Config, budget_slots, residual_base, validate
from .contract import EvalSet, Run, build_grid
from .episodes import EpisodeExperiment, build_motion, check_validation_sampling, episode_train_spec, read_record
from .tracking import TrackingConfig

# The tuned LQR's two force models: the env's discrete levels (nearest level to the LQR force) and a
# continuous force clipped to the cap (what a continuous learner commands).
TUNED_LQR_FORCES = {"lqr_tuned": "levels", "lqr_tuned_continuous": "continuous"}


def build_structure(conf) -> Structure:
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


@dataclasses.dataclass
class StructuralExperiment(EpisodeExperiment):
    cfg: Config
    structure: Structure
    motion: GroundMotion
    env_config: EnvConfig
    agent: Any  # the learner's config (DQNConfig, TD3Config, SACConfig)
    tracking: TrackingConfig
    env: Env
    runs: list[Run]
    env_params: dict[float, EnvParams]  # per delay
    filters: dict[float, FilterWeights]  # per delay (the filtered method's probe)
    run_params: RunParams  # stacked over runs
    l_max: int
    eval_motions: dict[str, GroundMotion]  # held-out records, read (and checked) before any compile
    n_slots: int  # episodes per run
    train_spec: TrainSpec
    residual_base: str | None

    family = "structural"
    eval_keys = ("peak_displacement", "peak_velocity", "peak_absolute_acceleration", "peak_relative_acceleration",
                 "peak_force", "mean_reward")
    selection = ("peak_displacement", False)  # best of training: the lowest peak displacement

    def describe(self) -> str:
        return (f"structure {self.structure.name} (T1 = {self.structure.periods[0]:.3f} s, zeta1 = "
                f"{self.structure.damping_ratios[0]:.3f}); motion '{self.motion.name}'; {self.n_slots} episodes of "
                f"{self.env.episode_steps} steps; filter length L_max = {self.l_max}")

    def make_evaluators(self, greedy):
        """``(during, final)``: ``fn(params, env_batch, index) -> metrics (runs,)`` of the greedy
        policies (``greedy(params, obs)``, the learner's) on a record (deterministic: ``index``, the
        evaluation's number, is not needed)."""
        metrics_fn, _ = evaluate.make_evaluator(self.env, greedy)
        fn = lambda params, env, index=None: metrics_fn(params, env)  # noqa: E731
        return fn, fn

    def make_abstaining_evaluator(self):
        learner = self.train_spec.learner
        if getattr(learner, "idle_action", 0) is None:  # DQN on an env that names no idle action
            learner = dataclasses.replace(learner, idle_action=zero_force_action(self))
        return evaluate.make_abstaining_evaluator(self.env, learner.abstain)

    def training_record_name(self) -> str:
        """The training record's key in ``results["evaluations"]`` (always the first)."""
        return self.motion.name or "training motion"

    def eval_sets(self, run_params) -> dict:
        """The training record (in-sample, or the synthetic reference draw), then each held-out
        record, scored with the training normalisers."""
        protocol = "in_sample" if self.train_spec.episode_params is None else "training_reference"
        out = {self.training_record_name(): EvalSet(protocol, run_params.env, self.env_params)}
        for name, motion in self.eval_motions.items():
            per_delay = {d: make_params(self.structure, motion, self.env_config, d).replace(
                sensor_scale=p.sensor_scale, reward_scale=p.reward_scale, base_gain=p.base_gain)
                for d, p in self.env_params.items()}
            stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *[per_delay[r.delay_s] for r in self.runs])
            out[name] = EvalSet("held_out", pad_runs(stacked, run_params.seed.shape[0])[0], per_delay)
        return out

    def reference_rows(self, eval_sets: dict) -> dict:
        """``{record: {"uncontrolled": metrics, "lqr": {delay: metrics}, "lqr_no_predictor": ...,
        "bounds": ...}}``: the LQR rows with ``eval.lqr``, the bounds with ``eval.bounds``
        (:func:`experiment_bounds`)."""
        out = {record: {"uncontrolled": evaluate.uncontrolled_metrics(self.env, next(iter(s.per_delay.values())))}
               for record, s in eval_sets.items()}
        if self.cfg.eval.lqr:
            for record, rows in lqr_rows(self, eval_sets).items():
                out[record].update(rows)
        if self.cfg.eval.bounds:
            for record, block in experiment_bounds(self, list(eval_sets)).items():
                out[record]["bounds"] = block
        return out

    def validation_scores(self, abstaining, params, candidates, run_params) -> dict:
        """``{"validation_improvement": (runs, candidates)}``: each candidate's mean peak-displacement
        improvement [%] over the structure's uncontrolled peak on the validation windows. Never acting
        (the first) is 0, but in a residual env, where it leaves the base law acting, it is scored as
        every margin is."""
        n, padded = len(self.runs), run_params.seed.shape[0]
        windows = self.validation_windows()
        reference = next(iter(self.env_params.values()))
        scores = np.zeros((n, len(candidates)))
        first = 0 if self.env_config.residual else 1
        for w in windows:
            unc = evaluate.uncontrolled_metrics(self.env, reference.replace(ground_windows=w))["peak_displacement"]
            env_batch = run_params.env.replace(ground_windows=jnp.broadcast_to(
                w, (padded,) + w.shape).astype(reference.ground_windows.dtype))
            for c, margin in enumerate(candidates[first:], start=first):
                peak = np.asarray(abstaining(params, jnp.full((padded,), margin, jnp.float32),
                                             env_batch)["peak_displacement"])[:n]
                scores[:, c] += 100.0 * (1.0 - peak / unc) / len(windows)
        return {"validation_improvement": scores}

    def extra_results(self, params, calibration) -> dict:
        out = dict(structure=self.structure.name, motion=self.motion.name, acceleration=self.cfg.env.acceleration,
                   control_dt=self.env_config.control_dt)
        if self.env_config.residual:  # the base law each delay's action corrects [N per m, N per m/s]
            out["residual_base_gains"] = {str(d): np.asarray(p.base_gain).tolist() for d, p in self.env_params.items()}
        return out

    def figure_data(self, params, run_params, history) -> dict:
        """The monitored floor's displacement [m] at every control step under each final greedy
        policy on the training record, beside the uncontrolled one."""
        hist = evaluate.make_evaluator(self.env, self.train_spec.learner.greedy)[1](params, run_params.env)
        monitored = self.structure.monitored
        uncontrolled = evaluate.uncontrolled_history(self.env, next(iter(self.env_params.values())))
        return dict(mean_reward=np.asarray(history["mean_reward"]),
                    displacement=np.asarray(hist["displacement"])[:len(self.runs), :, monitored],
                    uncontrolled_displacement=uncontrolled["displacement"][:, monitored],
                    time=np.arange(1, self.env.episode_steps + 1) * self.env_config.control_dt)


def zero_force_action(exp: StructuralExperiment) -> int:
    """The action whose force level is closest to zero: what an abstaining policy does instead."""
    return int(np.argmin(np.abs(exp.env_config.levels)))


def lqr_rows(exp: StructuralExperiment, eval_sets: dict) -> dict:
    """``{record: {"lqr": {delay: metrics}, "lqr_no_predictor": ...}}``: the LQR (``eval.lqr_r_weight``)
    with and without its delay predictor."""
    # The LQR commands what the env's actions can: a force level (discrete) or a clipped force (continuous).
    force = "continuous" if exp.env.action_dim else "levels"
    controller = lqr.make_lqr(exp.structure, exp.env_config, r_weight=exp.cfg.eval.lqr_r_weight, force=force)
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
    motions = {record_names[0]: exp.motion, **exp.eval_motions}
    out = {record: {} for record in record_names}
    levels_cfg = dataclasses.replace(cfg, action="discrete", residual=False)  # the bounds' own rollouts index levels
    for d in exp.env_params:
        tuned = {name: tuned_lqr(exp.structure, exp.motion, delay_s=d, env_config=levels_cfg, force=force)
                 for name, force in TUNED_LQR_FORCES.items()}
        for record, motion in motions.items():
            plan = clairvoyant_bound(exp.structure, motion, delay_s=d, force_max=force_max, **kw)
            out[record][str(d)] = {
                "uncontrolled_peak_displacement": plan.uncontrolled_peak,
                "clairvoyant": {"peak_displacement": plan.peak_displacement, "gap": plan.gap,
                                "pre_arrival_peak": plan.pre_arrival_peak},
            }
            for name, force in TUNED_LQR_FORCES.items():
                chosen = tuned[name]
                score = chosen if motion is exp.motion else score_lqr(
                    exp.structure, motion, delay_s=d, r_weight=chosen.r_weight, env_config=levels_cfg, force=force)
                out[record][str(d)][name] = {"peak_displacement": score.peak_displacement,
                                             "peak_force": score.peak_force, "r_weight": chosen.r_weight,
                                             "tuned_on": record_names[0]}
    return out


def build(cfg: Config) -> StructuralExperiment:
    """Validate ``cfg`` and build every run; raises ConfigError/ValueError naming the key."""
    env_config, agent, tracking = validate(cfg)
    structure = build_structure(cfg.structure)
    motion = build_motion(cfg.ground_motion)
    env = make_env(structure, env_config)
    delays = [float(d) for d in cfg.grid.delays]
    gains = residual_base_gains(structure, motion, env_config, delays) if env_config.residual else {}
    env_params = {d: make_params(structure, motion, env_config, d, base_gain=gains.get(d)) for d in delays}
    filters = {}
    if "filtered" in cfg.methods.names:
        for d in delays:
            filters[d] = build_filter(env, env_params[d], threshold=cfg.target.filter_threshold,
                                      interpolation=cfg.target.filter_interpolation)
    steps = {d: env_config.delay_steps(d) for d in delays}
    grid = build_grid(cfg, delays, env_params, steps, agent.gamma, filters, "s")
    if cfg.abstain.margins:
        check_validation_sampling(env_config, env_params[delays[0]])
    n_slots = budget_slots(cfg, env_config.episode_steps)
    return StructuralExperiment(cfg, structure, motion, env_config, agent, tracking, env, grid.runs, env_params,
                                filters, grid.run_params, grid.l_max, load_eval_motions(cfg.eval.records), n_slots,
                                episode_train_spec(cfg, env, agent, env_config, n_slots), residual_base(cfg))


def residual_base_gains(structure: Structure, motion: GroundMotion, env_config: EnvConfig, delays) -> dict:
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


def load_eval_motions(paths) -> dict[str, GroundMotion]:
    motions = {}
    for i, p in enumerate(paths):
        motion = read_record(f"eval.records[{i}]", p)
        motions[motion.name or Path(p).stem] = motion
    return motions
