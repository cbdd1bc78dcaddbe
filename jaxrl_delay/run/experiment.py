"""From a validated config to the objects one program trains: the run grid.

Every combination of (method, delay, seed) in ``grid`` is one run. All runs share shapes,
so their :class:`RunParams` stack along a leading axis. A method becomes data here: each
run's :class:`TargetSpec` is built from its method name, its delay and (for the filtered
method) the reward response filter probed through that delay.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ..envs.response_filter import FilterWeights, build_filter
from ..envs.structural import Env, EnvConfig, EnvParams, make_env, make_params
from ..learn import targets
from ..learn.trainer import RunParams, TrainSpec
from ..physics.ground_motion import (
    GroundMotion,
    SyntheticMotionSpec,
    load_motion,
    scale_to_pga,
    synthetic_motion,
)
from ..physics.structure import (
    Structure,
    preset,
    sdof,
    sdof_from_period,
    shear_building,
)
from ..physics.synthetic import WindowSampler
from .config import Config, ConfigError, budget_slots, validate
from .evaluate import make_evaluator
from .tracking import TrackingConfig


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


def read_record(key: str, source, **kw) -> GroundMotion:
    """``load_motion(source)``, with any failure to find or read it as one :class:`ConfigError`
    that names the config key and the path."""
    try:
        return load_motion(str(source), **kw)
    except (OSError, ValueError, TypeError) as err:  # RecordFormatError is a ValueError
        raise ConfigError(f"{key}: cannot read the ground-motion record {str(source)!r}: {err}") from None


def build_motion(conf) -> GroundMotion:
    """The training motion (for source=synthetic, the reference draw that fixes the normalisers)."""
    if conf.source == "synthetic":
        motion = synthetic_motion(seed=conf.seed)
    else:
        kw = {}
        if conf.source != "default" and not str(conf.source).lower().endswith(".at2"):
            kw = {"dt": conf.dt, "units": conf.units}
        motion = read_record("ground_motion.source", conf.source, **kw)
    if conf.scale_to_pga is not None:
        motion = scale_to_pga(motion, conf.scale_to_pga)
    return motion


def window_sampler(env_config: EnvConfig) -> WindowSampler:
    """Clough-Penzien draws shaped as the env's ground windows (the synthetic training distribution)."""
    return WindowSampler(SyntheticMotionSpec(), env_config.control_dt, env_config.episode_steps)


def scaled_to_pga(windows, pga):
    """One draw's windows scaled to peak ground acceleration ``pga`` [m/s^2] (unchanged if None)."""
    if pga is None:
        return windows
    return windows * (pga / jnp.maximum(jnp.max(jnp.abs(windows)), 1e-12))


def synthetic_episode_params(conf, env_config: EnvConfig):
    """For ``ground_motion.source=synthetic``: ``episode_params(key, params)`` that gives every
    episode a fresh Clough-Penzien draw (scaled to ``ground_motion.scale_to_pga`` if set), inside
    the training program (see :class:`jaxrl_delay.learn.trainer.TrainSpec`); otherwise None."""
    if conf.source != "synthetic":
        return None
    sampler = window_sampler(env_config)

    def episode_params(key, params):
        windows = scaled_to_pga(sampler(key), conf.scale_to_pga)
        return params.replace(ground_windows=windows.astype(params.ground_windows.dtype))

    return episode_params


# The validation motions' key: one fixed set for every run and seed, on a key no training draw uses
# (training draws fold the run's seed and the episode index into PRNGKey(seed)).
VALIDATION_KEY = 0x5A1E


def validation_windows(conf, env_config: EnvConfig, n: int, intensities=(1.0,)) -> jnp.ndarray:
    """``(len(intensities) n, episode_steps, substeps + 1)`` ground windows [m/s^2]: ``n``
    Clough-Penzien draws from the synthetic training distribution (scaled to
    ``ground_motion.scale_to_pga`` if set), then each of them times every one of ``intensities``
    (intensity-major: all draws at the first, then at the second, ...), on which an abstaining
    policy's margin is chosen. They are never a record the policy is scored on."""
    sampler = window_sampler(env_config)
    keys = jax.random.split(jax.random.PRNGKey(VALIDATION_KEY), n)
    draws = jax.vmap(lambda k: scaled_to_pga(sampler(k), conf.scale_to_pga))(keys)
    return jnp.concatenate([float(i) * draws for i in intensities])  # x 1.0 is exact: the draws themselves


@dataclasses.dataclass(frozen=True)
class Run:
    """One (method, delay, seed) of the grid; ``delay`` is in ``delay_unit`` ("s" for the
    structural env, "steps" for a gymnax env)."""

    index: int
    method: str
    delay: float
    seed: int
    delay_unit: str = "s"

    @property
    def delay_s(self) -> float:
        if self.delay_unit != "s":
            raise AttributeError(f"run {self.label}: its delay is in {self.delay_unit}, not seconds")
        return self.delay

    @property
    def label(self) -> str:
        unit = "s" if self.delay_unit == "s" else "steps"
        return f"{self.method}|{self.delay:g}{unit}|seed{self.seed}"

    def to_json(self) -> dict:
        """As results.json keeps it (``delay_s`` too for seconds, the key the reports read)."""
        out = dataclasses.asdict(self)
        if self.delay_unit == "s":
            out["delay_s"] = self.delay
        return out


class EpisodeExperiment:
    """What the structural env's and a building's experiments share: delays in seconds, one episode
    per slot, and training on ``cfg.ground_motion`` (a fresh synthetic motion every episode when
    its source is synthetic). A subclass has ``cfg``, ``env``, ``env_config``, ``agent`` and
    ``n_slots``."""

    delay_unit = "s"
    slot_name = "episode"  # what one slot of the schedules is

    @property
    def env_id(self) -> str:
        return self.cfg.env.id

    @property
    def slot_steps(self) -> int:
        return self.env.episode_steps

    @property
    def train_spec(self) -> TrainSpec:
        return TrainSpec(env=self.env, agent=self.agent, n_episodes=self.n_slots,
                         episode_params=synthetic_episode_params(self.cfg.ground_motion, self.env_config))


@dataclasses.dataclass
class Experiment(EpisodeExperiment):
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

    kind = "structural"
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
        metrics_fn, _ = make_evaluator(self.env, greedy)
        fn = lambda params, env, index=None: metrics_fn(params, env)  # noqa: E731
        return fn, fn


def method_spec(method: str, delay_steps: int, conf, gamma: float, flt: FilterWeights | None, l_max: int):
    scale = conf.scaling
    if method == "one_step":
        return targets.one_step(gamma, l_max, scale=scale)
    if method == "n_step":
        return targets.n_step(conf.n_step, gamma, l_max, scale=scale)
    if method == "delay_shifted":
        return targets.delay_shifted(delay_steps, conf.n_step, gamma, l_max, scale=scale)
    if method == "filtered":
        if conf.filter_bootstrap == "after_cut":
            return targets.filtered(flt.weights, l_max, bootstrap="after_cut",
                                    after_cut_value=flt.after_cut_value, scale=scale)
        return targets.filtered(flt.weights, l_max, bootstrap="geometric", gamma=gamma, scale=scale)
    raise ValueError(f"agent.methods: unknown method {method!r}")


def method_length(method: str, delay_steps: int, conf, flt: FilterWeights | None) -> int:
    return {
        "one_step": 1,
        "n_step": conf.n_step,
        "delay_shifted": delay_steps + conf.n_step,
        "filtered": flt.length if flt is not None else 1,
    }[method]


def build(cfg: Config) -> Experiment:
    """Validate ``cfg`` and build every run; raises ConfigError/ValueError naming the key."""
    env_config, agent, tracking = validate(cfg)
    structure = build_structure(cfg.structure)
    motion = build_motion(cfg.ground_motion)
    env = make_env(structure, env_config)
    delays = [float(d) for d in cfg.grid.delays]
    gains = residual_base_gains(structure, motion, env_config, delays) if env_config.residual else {}
    env_params = {d: make_params(structure, motion, env_config, d, base_gain=gains.get(d)) for d in delays}
    filters = {}
    methods = list(cfg.agent.methods)
    if "filtered" in methods:
        for d in delays:
            filters[d] = build_filter(
                env, env_params[d], threshold=cfg.target.filter_threshold,
                interpolation=cfg.target.filter_interpolation,
            )
    steps = {d: env_config.delay_steps(d) for d in delays}
    l_max = max(
        method_length(m, steps[d], cfg.target, filters.get(d))
        for m in methods
        for d in delays
    )
    runs, params = [], []
    for i, (method, d, seed) in enumerate(itertools.product(methods, delays, cfg.grid.seeds)):
        runs.append(Run(i, method, d, int(seed), "s"))
        spec = method_spec(method, steps[d], cfg.target, agent.gamma, filters.get(d), l_max)
        params.append(RunParams(env=env_params[d], target=spec, seed=jnp.asarray(int(seed), jnp.uint32)))
    run_params = jax.tree.map(lambda *xs: jnp.stack(xs), *params)
    if cfg.agent.abstain_margins:
        _check_validation_sampling(env_config, env_params[delays[0]])
    return Experiment(cfg, structure, motion, env_config, agent, tracking, env, runs, env_params, filters, run_params,
                      l_max, load_eval_motions(cfg.eval.records), budget_slots(cfg, env_config.episode_steps))


def residual_base_gains(structure: Structure, motion: GroundMotion, env_config: EnvConfig, delays) -> dict:
    """``{delay [s]: (2n,) gain}``: a residual env's base law per delay, the tuned LQR's
    (:func:`jaxrl_delay.baselines.bounds.tuned_lqr` with a continuous, clipped force: the LQR on
    the exact predictor's state, its force price tuned on ``motion``, the training record, as the
    ``lqr_tuned_continuous`` rows are). Where doing nothing wins the tuning, the gain is zero and the
    learner acts alone."""
    from ..baselines.bounds import tuned_lqr

    plain = dataclasses.replace(env_config, action="discrete", residual=False)  # the tuning's own rollouts
    out = {}
    for d in delays:
        tuned = tuned_lqr(structure, motion, delay_s=d, env_config=plain, force="continuous")
        out[d] = np.zeros(2 * structure.n_dof) if tuned.gain is None else np.asarray(tuned.gain, np.float64)
    return out


def _check_validation_sampling(env_config: EnvConfig, params: EnvParams) -> None:
    """Validation draws must share the training motion's samples per control step (the env's
    ground-motion operator is built for that count)."""
    try:
        sampler = window_sampler(env_config)
    except ValueError as err:
        raise ConfigError(f"agent.abstain_margins: no synthetic validation motions for this env: {err}") from None
    have = params.ground_windows.shape[-1] - 1
    if sampler.substeps != have:
        raise ConfigError(
            f"agent.abstain_margins: the validation motions are sampled every {SyntheticMotionSpec().dt} s "
            f"({sampler.substeps} samples per control step) but the training motion has {have}; resample the "
            f"record to {SyntheticMotionSpec().dt} s or set agent.abstain_margins=[]")


def load_eval_motions(paths) -> dict[str, GroundMotion]:
    motions = {}
    for i, p in enumerate(paths):
        motion = read_record(f"eval.records[{i}]", p)
        motions[motion.name or Path(p).stem] = motion
    return motions
