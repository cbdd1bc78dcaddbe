"""Structured Hydra configs: the schema every YAML under ``conf/`` is checked against.

The schema is registered in Hydra's ConfigStore, so a wrong type, an unknown key or a value
outside a closed set (every closed set is an Enum: :class:`Observe`, :class:`Action`, ...) is
refused by Hydra itself, naming the key. Values that are well typed but impossible (a negative
mass, a delay longer than the episode) are refused by :func:`validate`, which builds the library's
objects (:class:`EnvConfig`, the learner's config, ...) and names the key too. Both happen before
anything is compiled.

One source of defaults: the ``env``, ``agent`` and ``tracking`` nodes are *derived* from the
library's dataclasses (:func:`schema_of`; the ``agent`` node from the learner's registered config
type, :func:`learner_schema`), and :func:`library_config` converts back. The agent is chosen in
orthogonal parts (``agent=<learner> observe=... residual=... abstain=... methods=...``), each its
own node; the groups and keys are in docs/configuration.md.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from dataclasses import dataclass, field
from operator import attrgetter
from pathlib import Path
from typing import Any, Callable, List, Optional, Union

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, OmegaConf

from .. import data
from ..envs.structural import EnvConfig
from ..learn import registry as learner_registry
from ..renamed import AGENTS, upgrade_in_hydra
from .tracking import TrackingConfig

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"
# Old names keep working in every composition. Here, not in register(): a launcher's worker that
# unpickles a config imports this module before it composes its job.
upgrade_in_hydra()


class Choice(str, enum.Enum):
    """A settled choice: its members' names are the values a config writes (``str`` so that a
    member compares equal to, and serialises as, its name)."""

    def __str__(self) -> str:
        return self.value


def _choice(name: str, members: str):
    return Choice(name, [(m, m) for m in members.split()], module=__name__)


Observe = _choice("Observe", "paper pending predicted")  # what the learner observes beyond the env's state
Residual = _choice("Residual", "none lqr_tuned lqg sample_lqg")  # the base controller a residual learner corrects
Method = _choice("Method", "one_step n_step delay_shifted filtered")  # a target method (learn/targets.py)
FilterBootstrap = _choice("FilterBootstrap", "after_cut geometric")
FilterInterpolation = _choice("FilterInterpolation", "geometric linear")
TargetScaling = _choice("TargetScaling", "none sum")
FilterSource = _choice("FilterSource", "shifted measured")
Action = _choice("Action", "discrete continuous")  # env.action: 11 force levels (DQN) or a continuous force
Penalise = _choice("Penalise", "applied commanded")  # which force the penalty prices
RewardCriteria = _choice("RewardCriteria", "peak normed")  # a building's reward: J1/J2's peaks or J4/J5's mean squares
Acceleration = _choice("Acceleration", "relative absolute")  # the acceleration the reward scores
GroundInterpolation = _choice("GroundInterpolation", "linear hold")  # the ground motion between samples
ForceUnit = _choice("ForceUnit", "N kN")  # the unit env.force_penalty is per
StructurePreset = _choice("StructurePreset", "paper paper_matched three_story")
BuildingDamping = _choice("BuildingDamping", "rayleigh modal")
MotionUnits = _choice("MotionUnits", "m/s2 g cm/s2")  # a one-column text record's units

OBSERVATIONS = {"paper": {}, "pending": {"observe_pending": True}, "predicted": {"observe_predicted": True}}
# The config keys of learner fields that count slots; the library fields keep their own names.
SLOT_KEYS = {"target_period_episodes": "target_period_slots", "learning_starts_episodes": "learning_starts_slots"}
# Closed sets of the env's library fields, typed as Enums in the env schema.
ENV_CHOICES = {"action": Action, "penalise": Penalise, "acceleration": Acceleration,
               "ground_interpolation": GroundInterpolation, "force_unit": ForceUnit}


def _hydra_type(hint):
    """The OmegaConf-supported annotation for a library field's type (tuples become lists)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        return Optional[_hydra_type(inner[0])]
    if origin in (tuple, list):
        return List[_hydra_type(args[0])] if args else List[typing.Any]
    return hint


def _default(value):
    if isinstance(value, (tuple, list)):
        return field(default_factory=lambda value=tuple(value): list(value))
    return field(default=value)


def schema_of(library_class, *, name: str, exclude=(), replace=None, extra=(), choices=None, keys=None):
    """A Hydra schema dataclass with ``library_class``'s fields and defaults.

    ``exclude``: library fields the command line sets another way. ``replace``: ``{field:
    (annotation, default)}`` for fields whose schema default differs on purpose. ``extra``:
    ``(name, annotation, default)`` fields the library class does not have. ``choices``: ``{field:
    Enum}`` for string fields with a closed set of values. ``keys``: ``{field: config key}`` for
    fields whose config key has another name (:func:`library_config` maps them back).
    """
    hints = typing.get_type_hints(library_class)
    replace, choices, keys = replace or {}, choices or {}, keys or {}
    fields = []
    for f in dataclasses.fields(library_class):
        if f.name in exclude or typing.get_origin(hints[f.name]) is Callable or hints[f.name] is Callable:
            continue
        hint, default = replace.get(f.name, (_hydra_type(hints[f.name]), f.default))
        if f.name in choices:
            hint, default = choices[f.name], choices[f.name](default)
        fields.append((keys.get(f.name, f.name), hint, _default(default)))
    fields += [(n, hint, _default(default)) for n, hint, default in extra]
    schema = dataclasses.make_dataclass(name, fields)
    schema.__module__ = __name__  # so the class pickles by reference (launchers ship configs to workers)
    globals()[name] = schema
    schema.__doc__ = f"The Hydra schema of :class:`{library_class.__module__}.{library_class.__name__}`."
    return schema


def _plain(value):
    return value.value if isinstance(value, enum.Enum) else value


def library_config(library_class, node, keys=None, **values):
    """``library_class`` from a schema node (lists back to tuples, Enum members back to strings);
    ``keys``: ``{field: config key}`` as given to :func:`schema_of`; ``values`` override fields."""
    hints = typing.get_type_hints(library_class)
    keys = keys or {}
    kwargs = {}
    for f in dataclasses.fields(library_class):
        key = keys.get(f.name, f.name)
        if f.name in values:
            kwargs[f.name] = values[f.name]
        elif hasattr(node, key):
            value = _plain(getattr(node, key))
            hint = hints[f.name]
            tuple_typed = tuple in (typing.get_origin(hint), *map(typing.get_origin, typing.get_args(hint)))
            kwargs[f.name] = tuple(value) if tuple_typed and value is not None else value
    return library_class(**kwargs)


STRUCTURAL_ENV_ID = "StructuralControl-v0"
EnvConf = schema_of(
    EnvConfig, name="EnvConf", exclude=("observe_pending", "observe_predicted", "residual"),  # the agent sets them
    replace={"d_max_steps": (Optional[int], None)},  # null: sized to the grid's longest delay
    choices=ENV_CHOICES,
    extra=(("id", str, STRUCTURAL_ENV_ID),),  # env=structural: the structure under an earthquake (delays in s)
)


@dataclass
class GymnaxFilterConf:
    """How the filtered method's reward response filter is measured from a gymnax env
    (:func:`jaxrl_delay.envs.measured_filter.measured_filter`; ``target.filter_threshold`` is its p)."""

    # shifted: measured without delay, moved by each delay | measured: at each delay
    source: FilterSource = FilterSource.shifted
    horizon: int = 200  # env steps the probe follows an action
    n_states: int = 1024  # states along random rollouts at which one action is perturbed
    spacing: int = 10  # env steps between those states
    perturbed_action: int = 1
    first_action: int = 0


@dataclass
class GymnaxEnvConf:
    """env=gymnax: any gymnax env with a discrete (DQN) or Box (TD3, SAC) action space under
    ``DelayedAction``; delays in its own steps.

    Training plays segments of ``segment_steps`` env steps in which episodes end and restart, so
    the budget (``train.env_steps``) is exact. Evaluation plays ``eval_episodes`` greedy episodes per
    run at every evaluation point and ``final_eval_episodes`` at the end, on keys every run shares.
    """

    id: str = "CartPole-v1"
    # Acts while the delay line fills: one action, or a list acting in turn (CartPole has no noop: ten
    # pushes to one side topple the pole before a 10-step delay lets any chosen action act).
    # null: the zero action of a Box env; [0, 1] (alternating) for a discrete env.
    noop_action: Any = None
    segment_steps: int = 500
    eval_episodes: int = 10
    final_eval_episodes: int = 100
    filter: GymnaxFilterConf = field(default_factory=GymnaxFilterConf)


BUILDING_ENV_ID = "Building-v0"
# The held-out benchmark records (labels of jaxrl_delay.run.lqg_reference.RECORDS), never trained on.
BENCHMARK_RECORDS = ("El Centro", "Kobe", "Northridge")


@dataclass
class BuildingEnvConf:
    """env=building: a benchmark building (:func:`jaxrl_delay.physics.presets.benchmark_building`)
    with one continuous action per device (:mod:`jaxrl_delay.envs.structural`); delays in seconds.

    Floors and stories are numbered as engineers write them: floor 1 is the first floor above the
    ground, story 1 joins the ground to floor 1 (converted to the env's 0-based indices). Training
    plays a fresh synthetic Clough-Penzien motion every episode (``ground_motion=synthetic``); the
    benchmark ``records`` at their ``intensities`` are held out, scored only at the end (J criteria).
    """

    id: str = BUILDING_ENV_ID
    building: str = "ohtori_3story"  # ohtori_3story | ohtori_9story | ohtori_20story | eight_story
    devices_per_story: Optional[List[int]] = None  # null: the preset's layout
    force_cap: float = 1.0e6  # N, per device
    accelerometer_floors: Optional[List[int]] = None  # 1 = first floor above the ground; null: every floor
    drift_stories: List[int] = field(default_factory=list)  # 1 = ground to floor 1
    observe_ground: bool = True
    full_state: bool = False  # observe x = [u, u'] instead of the sensors (then no accelerometers, no drifts)
    noise_rms: float = 0.0  # relative to each sensor's uncontrolled peak
    actuator_lag_s: Optional[float] = None  # s, first-order actuator; null: none
    control_dt: float = 0.01  # s
    episode_steps: int = 2000  # control steps per training episode
    d_max_steps: Optional[int] = None  # null: sized to the grid's longest delay
    reward_weights: List[float] = field(default_factory=lambda: [1.0, 1.0])  # drift ratio, absolute acceleration
    # peak: 1 - the worst story drift ratio and floor acceleration over their uncontrolled peaks (J1, J2 per
    # step); normed: 1 - their squares over the uncontrolled mean squares (the normed J4, J5's mean-square form)
    reward_criteria: RewardCriteria = RewardCriteria.peak
    force_penalty: float = 0.0  # reward lost per unit of sum_k |f_k| / cap_k
    correction_scale: float = 1.0  # residual=lqg or sample_lqg: the correction's reach, a fraction of each cap
    records: List[str] = field(default_factory=lambda: list(BENCHMARK_RECORDS))
    intensities: Optional[List[List[float]]] = None  # one list per record; null: the benchmark's
    records_folder: Optional[str] = None  # a folder that holds every env.records file; null: each looked up by name


YIELDING_ENV_ID = "BuildingYielding-v0"
# The benchmark's own four record files (a user's copy), their ten cases zero-padded to t_f.
BENCHMARK_FILE_LABELS = ("benchmark El Centro", "benchmark Hachinohe", "benchmark Northridge", "benchmark Kobe")


@dataclass
class YieldingEnvConf(BuildingEnvConf):
    """env=building_yielding: the benchmark's 20-story frame with yielding members
    (:mod:`jaxrl_delay.envs.yielding`, :mod:`jaxrl_delay.physics.nonlinear_frame`), one continuous
    action per device (the benchmark's 25, 1000 kN each), at the frame's 0.01 s output step; the keys
    of env=building that apply to it, with the benchmark's defaults. Training plays a fresh synthetic
    motion every episode; the benchmark's ten cases on its own record files (``records``) are held out
    and scored at the end by J1-J17 (J7-J10 the yielding frame's) beside the sample controller on the
    same frame. ``residual=sample_lqg`` corrects that controller. The frame trains in float32
    (``max_iter``: its Newton iteration cap per 0.005 s step).
    """

    id: str = YIELDING_ENV_ID
    building: str = "ohtori_20story"  # the only one: the frame is the 20-story's
    accelerometer_floors: Optional[List[int]] = field(default_factory=lambda: [4, 8, 12, 16, 20])
    records: List[str] = field(default_factory=lambda: list(BENCHMARK_FILE_LABELS))
    max_iter: int = 60


LEARNER_SCHEMAS: dict[str, type] = {}  # learner name -> its agent node's schema, built once
_SCHEMA_SOURCES: dict[str, type] = {}  # learner name -> the config type its schema was built from


def learner_schema(entry) -> type:
    """The ``agent`` node of a registered learner (:mod:`jaxrl_delay.learn.registry`): its config
    type's fields and defaults (the slot-counting ones under their :data:`SLOT_KEYS`), its
    ``learner`` name and an optional ``name`` (the results' agent label, :func:`agent_label`).
    Built once per learner, so that a config composed with it stays an instance of it."""
    if _SCHEMA_SOURCES.get(entry.name) is not entry.config_type:
        LEARNER_SCHEMAS[entry.name] = schema_of(
            entry.config_type, name=f"AgentConf_{entry.name}", keys=SLOT_KEYS, extra=(
                ("learner", str, entry.name),  # which learner trains: pick it with agent=<name>
                ("name", Optional[str], None),  # the results' agent label; null: the combination's (agent_label)
            ))
        _SCHEMA_SOURCES[entry.name] = entry.config_type
    return LEARNER_SCHEMAS[entry.name]


def __getattr__(name: str):
    """``AgentConf_<learner>``, built on first use: a config pickled to a launcher's worker (joblib,
    submitit) names its agent node's class before anything in the worker has registered it."""
    if name.startswith("AgentConf_") and name.removeprefix("AgentConf_") in learner_registry.names():
        return learner_schema(learner_registry.entry(name.removeprefix("AgentConf_")))
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _store_learner(entry) -> None:
    """ConfigStore ``agent/<name>_schema`` for every learner, and ``agent/<name>`` for one that has no
    YAML of its own in ``conf/agent/`` (a learner registered from outside the package)."""
    schema = learner_schema(entry)
    cs = ConfigStore.instance()
    cs.store(group="agent", name=f"{entry.name}_schema", node=schema)
    if not (CONF_DIR / "agent" / f"{entry.name}.yaml").exists():
        cs.store(group="agent", name=entry.name, node=schema)


@dataclass
class AbstainConf:
    """Abstention (``abstain=validated``; empty ``margins``: off). After training, each run's final
    policy acts only where its advantage over the idle action (zero force, or a zero correction)
    exceeds margin * |Q(idle)| (DQN: its best action's; TD3, SAC, BPQL: the actor's action by the
    critic), with the margin chosen from ``margins``, or "never act", on ``validation_motions``
    synthetic draws (never a scored record): by the mean peak-displacement improvement
    (env=structural) or the mean of 100 (1 - max(J1, J2)) (env=building)."""

    margins: List[float] = field(default_factory=list)
    validation_motions: int = 5
    # Each validation draw is also played at these multiples of its intensity (the benchmark scores records
    # at 0.5, 1 and 1.5 times theirs), so a margin must hold up on weaker and stronger shaking too.
    validation_intensities: List[float] = field(default_factory=lambda: [1.0])


@dataclass
class MethodsConf:
    """The target methods trained side by side in one program (``methods=paper`` or a list in
    ``methods.names``), each for every delay and seed of the grid."""

    names: List[Method] = field(default_factory=lambda: [Method.one_step])


TrackingConf = schema_of(TrackingConfig, name="TrackingConf")


@dataclass
class StructureConf:
    """A preset, or a custom SDOF / shear building (SI units)."""

    preset: Optional[StructurePreset] = StructurePreset.paper_matched  # null: a custom SDOF or shear building
    mass: Optional[float] = None  # kg (custom SDOF)
    stiffness: Optional[float] = None  # N/m (custom SDOF, or give period)
    damping: Optional[float] = None  # N s/m (custom SDOF, or give damping_ratio)
    period: Optional[float] = None  # s
    damping_ratio: Optional[float] = None  # -
    floor_masses: Optional[List[float]] = None  # kg (custom shear building)
    story_stiffnesses: Optional[List[float]] = None  # N/m
    actuator_floor: int = 0
    building_damping: BuildingDamping = BuildingDamping.rayleigh


@dataclass
class GroundMotionConf:
    """The training motion. ``source``: "default" (embedded synthetic), a .AT2 path, a text path,
    or "synthetic" (a fresh Clough-Penzien draw every episode: the generalisation protocol)."""

    source: str = "default"
    dt: Optional[float] = None  # s, for one-column text files
    units: MotionUnits = MotionUnits["m/s2"]  # one-column text files
    scale_to_pga: Optional[float] = None  # m/s^2
    seed: int = 1992  # for source=synthetic: the reference draw that sets the reward normalisers


@dataclass
class TargetConf:
    """How each method's target weights are built (see :mod:`jaxrl_delay.learn.targets`)."""

    n_step: int = 10
    filter_threshold: float = 0.15  # the paper's p
    filter_bootstrap: FilterBootstrap = FilterBootstrap.after_cut
    filter_interpolation: FilterInterpolation = FilterInterpolation.geometric  # envelope between peaks
    scaling: TargetScaling = TargetScaling.sum  # divide the reward weights by their total, or not


@dataclass
class GridConf:
    """The vmapped axes: every (method, delay, seed) combination is one run inside one program
    (the methods: ``methods.names``)."""

    seeds: List[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])
    delays: List[float] = field(default_factory=lambda: [0.0, 5.0, 10.0])  # s (env=structural) or env steps (gymnax)


@dataclass
class TrainConf:
    """The budget and the loop. Schedules count *slots*: an episode of the structural env, or a
    segment of ``env.segment_steps`` env steps of a gymnax env."""

    env_steps: Optional[int] = None  # the budget in env steps per run (a whole number of slots); null: slots
    slots: int = 1000  # the budget in slots when env_steps is null
    chunk_slots: int = 10  # slots per compiled call; progress, evaluation and checkpoints between
    devices: Optional[int] = None  # null: all local devices
    checkpoint_every_chunks: int = 1


@dataclass
class EvalConf:
    every_slots: int = 10  # greedy evaluation every this many slots (for best-of)
    records: List[str] = field(default_factory=list)  # held-out motions (.AT2 or text), never trained on
    chance_level: bool = True  # evaluate as many untrained networks as checkpoints, same best-of
    lqr: bool = True
    lqr_r_weight: Optional[float] = None
    bounds: bool = True  # the clairvoyant bound and the tuned LQR (a baseline) on the peak displacement, per record
    # and delay (env=building: lqr_hindsight, the full-state LQR chosen on each record x intensity in hindsight for
    # the smallest J1: an optimistic per-record selection, not a controller)


@dataclass
class Config:
    name: str = "paper_matched"
    env: Any = MISSING  # the env group: EnvConf (env=structural), GymnaxEnvConf (env=gymnax), BuildingEnvConf
    structure: StructureConf = field(default_factory=StructureConf)  # env=structural only
    ground_motion: GroundMotionConf = field(default_factory=GroundMotionConf)  # env=structural only
    agent: Any = MISSING  # the learner (agent=dqn|td3|sac|bpql|<registered>): its own node, learner_schema
    # paper: the env's observation | pending: plus the commands in flight | predicted: plus the Smith
    # predictor's state (the state the commands in flight lead to)
    observe: Observe = Observe.paper
    # The base controller a continuous learner's action corrects: lqr_tuned (env=structural: the LQR on the
    # exact predictor's state, its force price tuned per delay on the training record) or lqg (env=building:
    # the project's LQG on the env's sensors, designed for each delay).
    residual: Residual = Residual.none
    abstain: AbstainConf = field(default_factory=AbstainConf)  # abstain=none|validated
    methods: MethodsConf = field(default_factory=MethodsConf)  # methods=paper|one_step|...|delay_curve
    target: TargetConf = field(default_factory=TargetConf)
    grid: GridConf = field(default_factory=GridConf)
    train: TrainConf = field(default_factory=TrainConf)
    eval: EvalConf = field(default_factory=EvalConf)
    tracking: TrackingConf = field(default_factory=TrackingConf)
    figures: bool = True
    resume: bool = True  # continue from the run directory's checkpoint if there is one


def records_dir() -> str:
    """Where ``${records:}`` points: the folder of the records the package does not ship
    (:func:`jaxrl_delay.data.user_folder`). ``${record:NAME}`` names one record by file name
    (:func:`jaxrl_delay.data.default_path`)."""
    return str(data.user_folder())


def run_name(env_id: str) -> str:
    """The default ``name`` (the output folder's): ``paper_matched`` for the structural env (the main
    job's protocol), else the env's id."""
    return "paper_matched" if env_id == STRUCTURAL_ENV_ID else env_id


def register() -> None:
    cs = ConfigStore.instance()
    cs.store(name="schema", node=Config)
    cs.store(group="env", name="structural_schema", node=EnvConf)
    cs.store(group="env", name="gymnax_schema", node=GymnaxEnvConf)
    cs.store(group="env", name="building_schema", node=BuildingEnvConf)
    cs.store(group="env", name="building_yielding_schema", node=YieldingEnvConf)
    OmegaConf.register_new_resolver("records", records_dir, replace=True)
    OmegaConf.register_new_resolver("record", data.default_path, replace=True)
    OmegaConf.register_new_resolver("run_name", run_name, replace=True)
    learner_registry.on_register(_store_learner)  # agent=<name> for every learner, also one registered later


class ConfigError(ValueError):
    """A config value that is well typed but impossible; the message names the key."""


def require(condition: bool, key: str, value, why: str):
    """Raise a :class:`ConfigError` naming ``key`` and ``value`` unless ``condition`` holds."""
    if not condition:
        raise ConfigError(f"{key}: {why}, got {value!r}")


def is_structural(cfg: "Config") -> bool:
    """Whether ``cfg`` runs the structural env (``env=structural``) rather than a gymnax env or a building."""
    return not isinstance(cfg.env, (GymnaxEnvConf, BuildingEnvConf))


def is_building(cfg: "Config") -> bool:
    """Whether ``cfg`` runs a benchmark building (``env=building``)."""
    return isinstance(cfg.env, BuildingEnvConf)


def validate_seeds(grid: GridConf):
    require(len(grid.seeds) > 0, "grid.seeds", list(grid.seeds), "needs at least one seed")
    require(len(set(grid.seeds)) == len(grid.seeds), "grid.seeds", list(grid.seeds), "has duplicates")
    for s in grid.seeds:
        require(0 <= int(s) < 2**32, "grid.seeds", s, "each seed must be in [0, 2^32)")
    require(len(grid.delays) > 0, "grid.delays", list(grid.delays), "needs at least one delay")


def validate_grid(grid: GridConf, env):
    validate_seeds(grid)
    horizon = env.episode_steps * env.control_dt
    for d in grid.delays:
        require(d >= 0, "grid.delays", d, "delays must be non-negative (seconds)")
        require(d < horizon, "grid.delays", d, f"a delay must be shorter than the episode ({horizon:g} s)")


def validate_gymnax_grid(grid: GridConf, episode_limit: int):
    """A gymnax env's delays are whole numbers of its own steps, shorter than its episode limit."""
    validate_seeds(grid)
    for d in grid.delays:
        require(int(d) == d and d >= 0, "grid.delays", d, "a gymnax env's delays are whole numbers of env steps >= 0")
        require(d < episode_limit, "grid.delays", d,
               f"a delay must be shorter than the episode limit ({episode_limit} steps)")


def residual_base(cfg: "Config") -> Optional[str]:
    """The base controller a residual learner corrects (``residual``), or None."""
    return None if cfg.residual == Residual.none else str(cfg.residual)


def methods_of(cfg: "Config") -> list[str]:
    """The target methods trained side by side (``methods.names``), as plain strings."""
    return [str(m) for m in cfg.methods.names]


def _choices(overrides: str) -> dict:
    """The choices a combination of :data:`jaxrl_delay.renamed.AGENTS` makes, every group named
    (``observe=paper``, ``residual=none``, ``abstain=none`` where it names none), its methods as a tuple."""
    given = dict(o.split("=", 1) for o in overrides.split())
    choices = {"observe": "paper", "residual": "none", "abstain": "none", **given}
    choices["methods"] = tuple(OmegaConf.load(CONF_DIR / "methods" / f"{choices['methods']}.yaml").names)
    return choices


def agent_label(cfg: "Config") -> str:
    """The results' ``agent`` label: ``agent.name`` if set, else the name the combination of learner,
    observation, residual base, abstention and methods has in :data:`jaxrl_delay.renamed.AGENTS`
    (``paper``, ``safe``, ``td3``, ...), else those choices joined (``sac_pending_lqg_abstain``)."""
    if cfg.agent.name:
        return str(cfg.agent.name)
    mine = {"agent": str(cfg.agent.learner), "observe": str(cfg.observe), "residual": str(cfg.residual),
            "abstain": "validated" if cfg.abstain.margins else "none", "methods": tuple(methods_of(cfg))}
    for old, overrides in AGENTS.items():
        if "agent.name=" not in overrides and {k: v for k, v in _choices(overrides).items() if k in mine} == mine:
            return old
    parts = [mine["agent"], mine["observe"] * (mine["observe"] != "paper"),
             mine["residual"] * (mine["residual"] != "none"), "abstain" * bool(cfg.abstain.margins)]
    return "_".join(p for p in parts if p)


def validate_agent(cfg: "Config"):
    learner = str(cfg.agent.learner)
    entry = learner_registry.entry(learner)
    require(isinstance(cfg.agent, LEARNER_SCHEMAS[learner]), "agent.learner", learner,
            f"pick the learner with agent={learner} (the agent node holds {type(cfg.agent).__name__}'s fields)")
    methods = methods_of(cfg)
    require(len(methods) > 0, "methods.names", methods, "needs at least one method")
    require(len(set(methods)) == len(methods), "methods.names", methods, "has duplicates")
    abstain = cfg.abstain
    for m in abstain.margins:
        require(math.isfinite(m) and m >= 0, "abstain.margins", m,
               "each margin must be finite and non-negative (never acting is always a candidate)")
    require(abstain.validation_motions >= 1, "abstain.validation_motions", abstain.validation_motions,
            "must be at least 1")
    intensities = list(abstain.validation_intensities)
    require(len(intensities) > 0 and all(math.isfinite(i) and i > 0 for i in intensities),
            "abstain.validation_intensities", intensities, "needs positive, finite multiples of the draws' intensity")
    require(len(set(intensities)) == len(intensities), "abstain.validation_intensities", intensities, "has repeats")
    if cfg.residual != Residual.none:
        require(entry.continuous, "residual", str(cfg.residual),
                f"a residual corrects a continuous force: use a continuous learner (agent=sac, td3, ...), "
                f"not {learner}")
    if learner == "bpql":
        require(methods == ["delay_shifted"], "methods.names", methods,
                "bpql's critic learns Q(s_(t+d), a_t) from the delay-shifted target: methods=delay_shifted")
        require(cfg.observe == Observe.pending, "observe", str(cfg.observe),
                "bpql's actor acts on the augmented state: observe=pending")


def check_known_keys(cfg, schema=Config, prefix: str = "") -> None:
    """Refuse keys the schema does not have, also those added with Hydra's ``+key=value``
    (which bypasses struct mode and would otherwise be silently ignored)."""
    fields = {f.name: f for f in dataclasses.fields(schema)}
    for key in cfg.keys():
        path = f"{prefix}{key}"
        if key not in fields:
            raise ConfigError(f"{path}: unknown key (the schema {schema.__name__} has {sorted(fields)})")
        sub = fields[key].type
        sub = globals().get(sub, sub) if isinstance(sub, str) else sub
        if sub is Any and hasattr(cfg[key], "keys"):  # a config group's node carries its schema (env)
            sub = OmegaConf.get_type(cfg[key])
        if dataclasses.is_dataclass(sub) and hasattr(cfg[key], "keys"):
            check_known_keys(cfg[key], sub, prefix=f"{path}.")


def _validate_loop(cfg: Config):
    optional = [k for k in ("train.env_steps", "train.devices") if attrgetter(k)(cfg) is not None]
    for key in ("train.slots", "train.chunk_slots", "train.checkpoint_every_chunks", "eval.every_slots", *optional):
        require(attrgetter(key)(cfg) >= 1, key, attrgetter(key)(cfg), "must be at least 1")
    if cfg.ground_motion.scale_to_pga is not None:
        require(cfg.ground_motion.scale_to_pga > 0, "ground_motion.scale_to_pga",
               cfg.ground_motion.scale_to_pga, "must be positive (m/s^2)")


def _validate_target(t: TargetConf):
    require(t.n_step >= 1, "target.n_step", t.n_step, "must be at least 1")
    require(0 < t.filter_threshold < 1, "target.filter_threshold", t.filter_threshold, "must be in (0, 1)")


def budget_slots(cfg: Config, slot_steps: int) -> int:
    """The budget in slots of ``slot_steps`` env steps: ``train.env_steps`` (a whole number of
    slots) if set, else ``train.slots``."""
    steps = cfg.train.env_steps
    if steps is None:
        return cfg.train.slots
    require(steps % slot_steps == 0, "train.env_steps", steps,
           f"must be a whole number of slots of {slot_steps} env steps")
    return steps // slot_steps


def learner_config(cfg: Config):
    """The config of the learner ``agent.learner`` names (its registered config type), from the agent node."""
    config_type = learner_registry.entry(str(cfg.agent.learner)).config_type
    return library_config(config_type, cfg.agent, keys=SLOT_KEYS)


def is_continuous_learner(cfg: Config) -> bool:
    return learner_registry.entry(str(cfg.agent.learner)).continuous


def delay_line_steps(cfg: Config) -> int:
    """``env.d_max_steps``, or (null) the grid's longest delay in control steps of ``env.control_dt``."""
    if cfg.env.d_max_steps is not None:
        return int(cfg.env.d_max_steps)
    return int(max(round(float(d) / cfg.env.control_dt) for d in cfg.grid.delays))


def refuse_impossible_delays(env_config, delays) -> None:
    """Every delay [s] must be whole control steps the env's line can hold (``env_config.delay_steps``);
    a ConfigError naming ``grid.delays`` otherwise."""
    for d in delays:
        try:
            env_config.delay_steps(d)
        except ValueError as err:
            raise ConfigError(f"grid.delays: {err}") from None


def _env_config(cfg: Config) -> EnvConfig:
    control_dt = cfg.env.control_dt
    require(control_dt > 0, "env.control_dt", control_dt, "must be positive")
    env_config = library_config(EnvConfig, cfg.env, d_max_steps=delay_line_steps(cfg),
                                residual=cfg.residual != Residual.none, **OBSERVATIONS[str(cfg.observe)])
    refuse_impossible_delays(env_config, cfg.grid.delays)
    return env_config


def validate_common(cfg: Config):
    """The checks every env shares (the agent, the loop, the targets)."""
    validate_agent(cfg)
    _validate_loop(cfg)
    _validate_target(cfg.target)
    return learner_config(cfg), library_config(TrackingConfig, cfg.tracking)


def validate(cfg: Config):
    """Refuse impossible values of a structural config, naming the key. Returns the validated host
    objects ``(EnvConfig, the learner's config, TrackingConfig)``."""
    require(cfg.env.id == STRUCTURAL_ENV_ID, "env.id", cfg.env.id, f"env=structural runs {STRUCTURAL_ENV_ID}")
    validate_grid(cfg.grid, cfg.env)
    agent, tracking = validate_common(cfg)
    env_config = _env_config(cfg)
    wanted = "continuous" if is_continuous_learner(cfg) else "discrete"
    require(env_config.action == wanted, "env.action", env_config.action,
            f"agent.learner={cfg.agent.learner} needs env.action={wanted}")
    if env_config.episode_steps % agent.train_every:
        raise ConfigError(
            f"agent.train_every: must divide env.episode_steps ({env_config.episode_steps}), got {agent.train_every}"
        )
    require(cfg.residual not in (Residual.lqg, Residual.sample_lqg), "residual", str(cfg.residual),
            "env=structural corrects lqr_tuned (lqg and sample_lqg are env=building's)")
    budget_slots(cfg, env_config.episode_steps)
    return env_config, agent, tracking
