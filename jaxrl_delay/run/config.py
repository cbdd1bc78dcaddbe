"""Structured Hydra configs: the schema every YAML under ``conf/`` is checked against.

The schema is registered in Hydra's ConfigStore, so a wrong type or an unknown key is refused
by Hydra itself, naming the key. Values that are well typed but impossible (a negative mass,
a delay longer than the episode) are refused by :func:`validate`, which builds the validated
host objects (:class:`EnvConfig`, :class:`DQNConfig`, ...) and names the key too. Both happen
before anything is compiled.

One source of defaults: the ``env``, ``agent`` and ``tracking`` nodes are *derived* from the
library's dataclasses (:func:`schema_of`): same fields, same defaults, with Hydra-friendly types
(lists for tuples). A node adds only what the command line needs beyond the library (the agent's
``name``, its target ``methods`` and what it ``observe``-s) and :func:`library_config` converts
back. Each config group writes only its own node, so ``agent=X`` runs learner X.

The ``env`` group picks the environment: ``env=structural`` (the default: the structure, the
``structure`` and ``ground_motion`` groups, delays in seconds), ``env=gymnax`` (any discrete or
Box gymnax env under :class:`jaxrl_delay.envs.gymnax_delay.DelayedAction`, delays in its own steps)
or ``env=building`` (a benchmark building, one continuous force per device, delays in seconds,
trained on synthetic motions and scored on held-out records: :class:`BuildingEnvConf`).
``agent.learner`` picks DQN (discrete actions) or TD3 / SAC (continuous: ``env.action=continuous``
for the structural env, or a Box gymnax env).
Both run through the same stages (:mod:`jaxrl_delay.run.runner`).

Choices that change array shapes (structure size, episode length, network widths, what the
learner observes) are separate programs: sweep them with Hydra multirun. The ``grid`` axes
(seeds, delays) and the agent's ``methods`` share shapes and run inside one vmapped program.

Settled choices are Enums (:class:`Protocol`, :class:`Observe`, ...): Hydra itself refuses a value
that is not one of their members, naming the key.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from dataclasses import dataclass, field
from typing import Any, List, Optional, Union

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, OmegaConf

from .. import data
from ..envs.structural import EnvConfig
from ..learn.dqn import DQNConfig
from ..learn.learners import NAMES as LEARNER_NAMES
from ..learn.sac import SACConfig
from ..learn.td3 import TD3Config
from ..renamed import warn_renamed
from .tracking import TrackingConfig

METHODS = ("one_step", "n_step", "delay_shifted", "filtered")


class Choice(str, enum.Enum):
    """A settled choice: its members' names are the values a config writes (``str`` so that a
    member compares equal to, and serialises as, its name)."""

    def __str__(self) -> str:
        return self.value


def _choice(name: str, members: str):
    return Choice(name, [(m, m) for m in members.split()], module=__name__)


Protocol = _choice("Protocol", "in_sample held_out")  # train and score on one record | score on others
Observe = _choice("Observe", "paper pending predicted")  # what the learner observes beyond the env's state
FilterBootstrap = _choice("FilterBootstrap", "after_cut geometric")
FilterInterpolation = _choice("FilterInterpolation", "geometric linear")
TargetScaling = _choice("TargetScaling", "none sum")
FilterSource = _choice("FilterSource", "shifted measured")
# The learner each agent.learner names (the one table: jaxrl_delay.learn.learners.NAMES).
LEARNER_CONFIGS = {name: config for config, name in LEARNER_NAMES.items()}
LearnerName = _choice("LearnerName", " ".join(LEARNER_CONFIGS))  # DQN: discrete actions | TD3, SAC, BPQL: continuous

OBSERVATIONS = {"paper": {}, "pending": {"observe_pending": True}, "predicted": {"observe_predicted": True}}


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


def schema_of(library_class, *, name: str, exclude=(), replace=None, extra=()):
    """A Hydra schema dataclass with ``library_class``'s fields and defaults.

    ``exclude``: library fields the command line sets another way. ``replace``: ``{field:
    (annotation, default)}`` for fields whose schema default differs on purpose. ``extra``:
    ``(name, annotation, default)`` fields the library class does not have.
    """
    hints = typing.get_type_hints(library_class)
    replace = replace or {}
    fields = []
    for f in dataclasses.fields(library_class):
        if f.name in exclude:
            continue
        hint, default = replace.get(f.name, (_hydra_type(hints[f.name]), f.default))
        fields.append((f.name, hint, _default(default)))
    fields += [(n, hint, _default(default)) for n, hint, default in extra]
    schema = dataclasses.make_dataclass(name, fields)
    schema.__module__ = __name__  # so the class pickles by reference (launchers ship configs to workers)
    schema.__doc__ = f"The Hydra schema of :class:`{library_class.__module__}.{library_class.__name__}`."
    return schema


def library_config(library_class, node, **values):
    """``library_class`` from a schema node (lists back to tuples); ``values`` override fields."""
    hints = typing.get_type_hints(library_class)
    kwargs = {}
    for f in dataclasses.fields(library_class):
        if f.name in values:
            kwargs[f.name] = values[f.name]
        elif hasattr(node, f.name):
            value = getattr(node, f.name)
            hint = hints[f.name]
            tuple_typed = tuple in (typing.get_origin(hint), *map(typing.get_origin, typing.get_args(hint)))
            kwargs[f.name] = tuple(value) if tuple_typed and value is not None else value
    return library_class(**kwargs)


STRUCTURAL_ENV_ID = "StructuralControl-v0"
EnvConf = schema_of(
    EnvConfig, name="EnvConf", exclude=("observe_pending", "observe_predicted", "residual"),  # the agent sets them
    replace={"d_max_steps": (Optional[int], None)},  # null: sized to the grid's longest delay
    extra=(("id", str, STRUCTURAL_ENV_ID),),  # env=structural: the structure under an earthquake (delays in s)
)


@dataclass
class GymnaxFilterConf:
    """How the filtered method's reward response filter is measured from a gymnax env
    (:func:`jaxrl_delay.envs.measured_filter.measured_filter`; ``target.filter_threshold`` is its p)."""

    source: FilterSource = FilterSource.shifted  # shifted: measured without delay, moved by each delay | measured: at each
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
# The held-out benchmark records (labels of jaxrl_delay.run.benchmark_lqg.RECORDS), never trained on.
BENCHMARK_RECORDS = ("El Centro", "Kobe", "Northridge")


@dataclass
class BuildingEnvConf:
    """env=building: a benchmark building (:func:`jaxrl_delay.physics.buildings.benchmark_building`)
    with one continuous action per device (:mod:`jaxrl_delay.envs.building`); delays in seconds.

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
    force_penalty: float = 0.0  # reward lost per unit of sum_k |f_k| / cap_k
    correction_scale: float = 1.0  # agent.residual_on=lqg: the correction's reach, a fraction of each cap
    records: List[str] = field(default_factory=lambda: list(BENCHMARK_RECORDS))
    intensities: Optional[List[List[float]]] = None  # one list per record; null: the benchmark's
    records_folder: Optional[str] = None  # a folder that holds every env.records file; null: each looked up by name


def _continuous_fields():
    """TD3's and SAC's own fields (not DQN's), with their defaults: the agent node carries every
    learner's fields; the one ``agent.learner`` names reads its own and ignores the rest."""
    hints = {**typing.get_type_hints(TD3Config), **typing.get_type_hints(SACConfig)}
    dqn_fields = {f.name for f in dataclasses.fields(DQNConfig)}
    seen = {}
    for cls in (TD3Config, SACConfig):
        for f in dataclasses.fields(cls):
            if f.name not in dqn_fields and f.name not in seen:
                seen[f.name] = (f.name, _hydra_type(hints[f.name]), f.default)
    return tuple(seen.values())


AgentConf = schema_of(DQNConfig, name="AgentConf", extra=(
    ("name", str, "dqn"),  # the agent group's label
    ("learner", LearnerName, LearnerName.dqn),  # which learner trains: dqn | td3 | sac
    ("methods", List[str], ("one_step",)),  # target methods trained side by side (see METHODS)
    # paper: the env's observation | pending: plus the commands in flight | predicted: plus the Smith
    # predictor's state (structural env only)
    ("observe", Observe, Observe.paper),
    # Abstention (empty: off): after training, each run's final policy acts only where its advantage over
    # the zero force exceeds margin * |Q(zero force)| (DQN: its best action's; TD3, SAC, BPQL: the actor's
    # action by the critic), with the margin chosen from this list, or "never act", on `validation_motions`
    # synthetic draws (never a scored record): by the mean peak-displacement improvement (env=structural) or
    # the mean of 100 (1 - max(J1, J2)), the benchmark's peak drift ratio and acceleration (env=building).
    ("abstain_margins", List[float], ()),
    ("validation_motions", int, 5),
    # Each validation draw is also played at these multiples of its intensity (the benchmark scores records
    # at 0.5, 1 and 1.5 times theirs), so a margin must hold up on weaker and stronger shaking too.
    ("validation_intensities", List[float], (1.0,)),
    # Residual policy learning (null: off; continuous learners): the action is a correction added to a base
    # controller's force. lqr_tuned (env=structural): the tuned LQR's law (the LQR on the exact
    # predictor's state, its force price tuned per delay on the training record, continuous force). lqg
    # (env=building): the LQG sample controller on the env's sensors, designed for each delay.
    ("residual_on", Optional[str], None),
) + _continuous_fields())
RESIDUAL_BASES = ("lqr_tuned", "lqg")
LEGACY_RESIDUAL_BASES = {"causal_lqr": "lqr_tuned"}  # old value -> its name now (accepted with a warning)
TrackingConf = schema_of(TrackingConfig, name="TrackingConf")


@dataclass
class StructureConf:
    """A preset, or a custom SDOF / shear building (SI units)."""

    preset: Optional[str] = "paper_matched"  # paper | paper_matched | three_story | null (custom)
    mass: Optional[float] = None  # kg (custom SDOF)
    stiffness: Optional[float] = None  # N/m (custom SDOF, or give period)
    damping: Optional[float] = None  # N s/m (custom SDOF, or give damping_ratio)
    period: Optional[float] = None  # s
    damping_ratio: Optional[float] = None  # -
    floor_masses: Optional[List[float]] = None  # kg (custom shear building)
    story_stiffnesses: Optional[List[float]] = None  # N/m
    actuator_floor: int = 0
    building_damping: str = "rayleigh"  # rayleigh | modal


@dataclass
class GroundMotionConf:
    """The training motion. ``source``: "default" (embedded synthetic), a .AT2 path, a text path,
    or "synthetic" (a fresh Clough-Penzien draw every episode: the generalisation protocol)."""

    source: str = "default"
    dt: Optional[float] = None  # s, for one-column text files
    units: str = "m/s2"  # text files: m/s2 | g | cm/s2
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
    (the methods are the agent's, ``agent.methods``)."""

    seeds: List[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])
    delays: List[float] = field(default_factory=lambda: [0.0, 5.0, 10.0])  # s (env=structural) or env steps (gymnax)


@dataclass
class TrainConf:
    """The budget and the loop. Schedules count *slots*: an episode of the structural env, or a
    segment of ``env.segment_steps`` env steps of a gymnax env."""

    env_steps: Optional[int] = None  # the budget in env steps per run (a whole number of slots); null: episodes
    episodes: int = 1000  # the budget in slots when env_steps is null
    chunk_episodes: int = 10  # slots per compiled call; progress, evaluation and checkpoints between
    devices: Optional[int] = None  # null: all local devices
    checkpoint_every_chunks: int = 1


@dataclass
class EvalConf:
    every_episodes: int = 10  # greedy evaluation every this many slots (for best-of)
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
    protocol: Protocol = Protocol.in_sample  # in_sample (the paper's: train and test on one record) | held_out
    env: Any = MISSING  # the env group: EnvConf (env=structural), GymnaxEnvConf (env=gymnax), BuildingEnvConf
    structure: StructureConf = field(default_factory=StructureConf)  # env=structural only
    ground_motion: GroundMotionConf = field(default_factory=GroundMotionConf)  # env=structural only
    agent: AgentConf = field(default_factory=AgentConf)
    target: TargetConf = field(default_factory=TargetConf)
    grid: GridConf = field(default_factory=GridConf)
    train: TrainConf = field(default_factory=TrainConf)
    eval: EvalConf = field(default_factory=EvalConf)
    tracking: TrackingConf = field(default_factory=TrackingConf)
    figures: bool = True
    resume: bool = True  # continue from the run directory's checkpoint if there is one
    paper_reference: bool = True  # print the paper's reported numbers beside ours


def records_dir() -> str:
    """Where ``${records:}`` in a config points, the folder of the records the package does not ship:
    ``$JAXRL_DELAY_RECORDS``, else (in a source checkout) ``../shared/data/records`` beside the clone,
    else the package's own records; never relative to where the command runs. A config names a
    record by file name with ``${record:NAME}`` (:func:`jaxrl_delay.data.default_path`: looked up in
    every folder of :func:`jaxrl_delay.data.search_folders`)."""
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
    OmegaConf.register_new_resolver("records", records_dir, replace=True)
    OmegaConf.register_new_resolver("record", data.default_path, replace=True)
    OmegaConf.register_new_resolver("run_name", run_name, replace=True)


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


def upgrade_residual_base(agent):
    """Rename an old ``agent.residual_on`` value (:data:`LEGACY_RESIDUAL_BASES`) in place, warning with the new one."""
    old = agent.residual_on
    if old in LEGACY_RESIDUAL_BASES:
        new = LEGACY_RESIDUAL_BASES[old]
        warn_renamed(f"agent.residual_on={old}", f"agent.residual_on={new}", "the tuned LQR is a baseline, not a bound",
                     FutureWarning, stacklevel=4)
        agent.residual_on = new


def validate_agent(agent):
    upgrade_residual_base(agent)
    methods = list(agent.methods)
    require(len(methods) > 0, "agent.methods", methods, "needs at least one method")
    require(len(set(methods)) == len(methods), "agent.methods", methods, "has duplicates")
    for m in methods:
        require(m in METHODS, "agent.methods", m, f"each method must be one of {list(METHODS)}")
    require(agent.observe in OBSERVATIONS, "agent.observe", agent.observe, f"must be one of {list(OBSERVATIONS)}")
    for m in agent.abstain_margins:
        require(math.isfinite(m) and m >= 0, "agent.abstain_margins", m,
               "each margin must be finite and non-negative (never acting is always a candidate)")
    require(agent.validation_motions >= 1, "agent.validation_motions", agent.validation_motions, "must be at least 1")
    intensities = list(agent.validation_intensities)
    require(len(intensities) > 0 and all(math.isfinite(i) and i > 0 for i in intensities),
            "agent.validation_intensities", intensities, "needs positive, finite multiples of the draws' intensity")
    require(len(set(intensities)) == len(intensities), "agent.validation_intensities", intensities, "has repeats")
    if agent.residual_on is not None:
        require(agent.residual_on in RESIDUAL_BASES, "agent.residual_on", agent.residual_on,
                f"must be null or one of {list(RESIDUAL_BASES)}")
        require(str(agent.learner) != "dqn", "agent.residual_on", agent.residual_on,
                "a residual corrects a continuous force: use a continuous learner (agent=sac, td3, ...)")
    if str(agent.learner) == "bpql":
        require(methods == ["delay_shifted"], "agent.methods", methods,
                "bpql's critic learns Q(s_(t+d), a_t) from the delay-shifted target: [delay_shifted]")
        require(agent.observe == "pending", "agent.observe", str(agent.observe),
                "bpql's actor acts on the augmented state: pending")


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
    if cfg.train.env_steps is not None:
        require(cfg.train.env_steps >= 1, "train.env_steps", cfg.train.env_steps, "must be at least 1")
    for key in ("episodes", "chunk_episodes", "checkpoint_every_chunks"):
        value = getattr(cfg.train, key)
        require(value >= 1, f"train.{key}", value, "must be at least 1")
    require(cfg.eval.every_episodes >= 1, "eval.every_episodes", cfg.eval.every_episodes, "must be at least 1")
    if cfg.train.devices is not None:
        require(cfg.train.devices >= 1, "train.devices", cfg.train.devices, "must be at least 1")
    if cfg.ground_motion.scale_to_pga is not None:
        require(cfg.ground_motion.scale_to_pga > 0, "ground_motion.scale_to_pga",
               cfg.ground_motion.scale_to_pga, "must be positive (m/s^2)")


def _validate_target(t: TargetConf):
    require(t.n_step >= 1, "target.n_step", t.n_step, "must be at least 1")
    require(0 < t.filter_threshold < 1, "target.filter_threshold", t.filter_threshold, "must be in (0, 1)")


def budget_slots(cfg: Config, slot_steps: int) -> int:
    """The budget in slots of ``slot_steps`` env steps: ``train.env_steps`` (a whole number of
    slots) if set, else ``train.episodes``."""
    steps = cfg.train.env_steps
    if steps is None:
        return cfg.train.episodes
    require(steps % slot_steps == 0, "train.env_steps", steps,
           f"must be a whole number of slots of {slot_steps} env steps")
    return steps // slot_steps


def agent_config(cfg: Config):
    """The learner's config (:class:`DQNConfig`, :class:`TD3Config` or :class:`SACConfig`), as
    ``agent.learner`` names it."""
    return library_config(LEARNER_CONFIGS[str(cfg.agent.learner)], cfg.agent,
                          hidden=tuple(int(h) for h in cfg.agent.hidden))


def is_continuous_learner(cfg: Config) -> bool:
    return str(cfg.agent.learner) != "dqn"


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
                                residual=cfg.agent.residual_on is not None, **OBSERVATIONS[cfg.agent.observe])
    refuse_impossible_delays(env_config, cfg.grid.delays)
    return env_config


def validate_common(cfg: Config):
    """The checks every env shares (the agent, the loop, the targets)."""
    validate_agent(cfg.agent)
    _validate_loop(cfg)
    _validate_target(cfg.target)
    return agent_config(cfg), library_config(TrackingConfig, cfg.tracking)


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
    require(cfg.agent.residual_on in (None, "lqr_tuned"), "agent.residual_on", cfg.agent.residual_on,
            "env=structural corrects lqr_tuned (lqg is env=building's)")
    budget_slots(cfg, env_config.episode_steps)
    return env_config, agent, tracking
