"""Structured Hydra configs: the schema every YAML under ``conf/`` is checked against.

The schema is registered in Hydra's ConfigStore, so a wrong type or an unknown key is refused
by Hydra itself, naming the key. Values that are well typed but impossible (a negative mass,
a delay longer than the episode) are refused by :func:`validate`, which builds the validated
host objects (:class:`EnvConfig`, :class:`DQNConfig`, ...) and names the key too. Both happen
before anything is compiled.

Choices that change array shapes (structure size, episode length, network widths, whether
pending forces are observed) are separate programs: sweep them with Hydra multirun. The
``grid`` axes (seeds, delays, methods) share shapes and run inside one vmapped program.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import List, Optional

from hydra.core.config_store import ConfigStore

METHODS = ("one_step", "n_step", "delay_shifted", "filtered")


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
class EnvConf:
    control_dt: float = 0.01
    episode_steps: int = 6000
    d_max_steps: Optional[int] = None  # null: the longest delay in the grid
    force_max: float = 10e3
    n_actions: int = 11
    reward_weights: List[float] = field(default_factory=lambda: [1.0, 1.0, 1.0])
    force_penalty: float = 0.005
    force_unit: str = "kN"
    penalise: str = "applied"
    acceleration: str = "relative"
    ground_interpolation: str = "linear"
    observe_pending: bool = False
    observe_predicted: bool = False
    normalise_observation: bool = True


@dataclass
class AgentConf:
    """DQN hyperparameters (see :class:`jaxrl_delay.learn.dqn.DQNConfig`)."""

    name: str = "dqn"
    hidden: List[int] = field(default_factory=lambda: [40, 40])
    activation: str = "relu"
    learning_rate: float = 1e-3
    optimizer: str = "adam"
    loss: str = "huber"
    huber_delta: float = 1.0
    double: bool = False
    gamma: float = 0.99
    batch_size: int = 50
    train_every: int = 4
    updates_per_step: int = 1
    target_period_episodes: int = 1
    epsilon_start: float = 1.0
    epsilon_end: float = 0.1
    epsilon_decay_fraction: float = 0.5
    learning_starts_episodes: int = 1
    buffer_transitions: int = 60000
    max_grad_norm: float = 10.0


@dataclass
class TargetConf:
    """How each method's target weights are built (see :mod:`jaxrl_delay.learn.targets`)."""

    n_step: int = 10
    filter_threshold: float = 0.15  # the paper's p
    filter_bootstrap: str = "after_cut"  # after_cut | geometric
    filter_interpolation: str = "geometric"  # envelope between peaks: geometric | linear
    scaling: str = "sum"  # none | sum (divide reward weights by their total)


@dataclass
class GridConf:
    """The vmapped axes: every combination is one run inside one program."""

    seeds: List[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])
    delays: List[float] = field(default_factory=lambda: [0.0, 5.0, 10.0])  # s
    methods: List[str] = field(default_factory=lambda: ["one_step", "filtered"])


@dataclass
class TrainConf:
    episodes: int = 1000
    chunk_episodes: int = 10  # episodes per compiled call; progress, evaluation and checkpoints between
    devices: Optional[int] = None  # null: all local devices
    checkpoint_every_chunks: int = 1


@dataclass
class EvalConf:
    every_chunks: int = 1  # greedy evaluation on the training record every this many chunks (best-of)
    records: List[str] = field(default_factory=list)  # held-out motions (.AT2 or text), never trained on
    chance_level: bool = True  # evaluate as many untrained networks as checkpoints, same best-of
    lqr: bool = True
    lqr_r_weight: Optional[float] = None


@dataclass
class Config:
    name: str = "paper_matched"
    protocol: str = "in_sample"  # in_sample (the paper's: train and test on one record) | held_out
    structure: StructureConf = field(default_factory=StructureConf)
    ground_motion: GroundMotionConf = field(default_factory=GroundMotionConf)
    env: EnvConf = field(default_factory=EnvConf)
    agent: AgentConf = field(default_factory=AgentConf)
    target: TargetConf = field(default_factory=TargetConf)
    grid: GridConf = field(default_factory=GridConf)
    train: TrainConf = field(default_factory=TrainConf)
    eval: EvalConf = field(default_factory=EvalConf)
    figures: bool = True
    resume: bool = True  # continue from the run directory's checkpoint if there is one
    paper_reference: bool = True  # print the paper's reported numbers beside ours


def register() -> None:
    cs = ConfigStore.instance()
    cs.store(name="schema", node=Config)


class ConfigError(ValueError):
    """A config value that is well typed but impossible; the message names the key."""


def _check(condition: bool, key: str, value, why: str):
    if not condition:
        raise ConfigError(f"{key}: {why}, got {value!r}")


def validate_grid(grid: GridConf, env: EnvConf):
    _check(len(grid.seeds) > 0, "grid.seeds", list(grid.seeds), "needs at least one seed")
    _check(len(set(grid.seeds)) == len(grid.seeds), "grid.seeds", list(grid.seeds), "has duplicates")
    for s in grid.seeds:
        _check(0 <= int(s) < 2**32, "grid.seeds", s, "each seed must be in [0, 2^32)")
    _check(len(grid.delays) > 0, "grid.delays", list(grid.delays), "needs at least one delay")
    _check(len(grid.methods) > 0, "grid.methods", list(grid.methods), "needs at least one method")
    for m in grid.methods:
        _check(m in METHODS, "grid.methods", m, f"each method must be one of {list(METHODS)}")
    horizon = env.episode_steps * env.control_dt
    for d in grid.delays:
        _check(d >= 0, "grid.delays", d, "delays must be non-negative (seconds)")
        _check(d < horizon, "grid.delays", d, f"a delay must be shorter than the episode ({horizon:g} s)")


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
        if dataclasses.is_dataclass(sub) and hasattr(cfg[key], "keys"):
            check_known_keys(cfg[key], sub, prefix=f"{path}.")


def validate(cfg: Config):
    """Refuse impossible values, naming the key. Returns the validated host objects."""
    from ..envs.structural import EnvConfig
    from ..learn.dqn import DQNConfig

    validate_grid(cfg.grid, cfg.env)
    _check(cfg.protocol in ("in_sample", "held_out"), "protocol", cfg.protocol, "must be in_sample or held_out")
    _check(cfg.train.episodes >= 1, "train.episodes", cfg.train.episodes, "must be at least 1")
    _check(cfg.train.chunk_episodes >= 1, "train.chunk_episodes", cfg.train.chunk_episodes, "must be at least 1")
    _check(cfg.train.checkpoint_every_chunks >= 1, "train.checkpoint_every_chunks",
           cfg.train.checkpoint_every_chunks, "must be at least 1")
    _check(cfg.eval.every_chunks >= 1, "eval.every_chunks", cfg.eval.every_chunks, "must be at least 1")
    t = cfg.target
    _check(t.n_step >= 1, "target.n_step", t.n_step, "must be at least 1")
    _check(0 < t.filter_threshold < 1, "target.filter_threshold", t.filter_threshold, "must be in (0, 1)")
    _check(t.filter_bootstrap in ("after_cut", "geometric"), "target.filter_bootstrap", t.filter_bootstrap,
           "must be after_cut or geometric")
    _check(t.filter_interpolation in ("geometric", "linear"), "target.filter_interpolation",
           t.filter_interpolation, "must be geometric or linear")
    _check(t.scaling in ("none", "sum"), "target.scaling", t.scaling, "must be none or sum")
    if cfg.ground_motion.scale_to_pga is not None:
        _check(cfg.ground_motion.scale_to_pga > 0, "ground_motion.scale_to_pga",
               cfg.ground_motion.scale_to_pga, "must be positive (m/s^2)")
    if cfg.train.devices is not None:
        _check(cfg.train.devices >= 1, "train.devices", cfg.train.devices, "must be at least 1")
    control_dt = cfg.env.control_dt
    _check(control_dt > 0, "env.control_dt", control_dt, "must be positive")
    delay_steps = [round(d / control_dt) for d in cfg.grid.delays]
    d_max = cfg.env.d_max_steps if cfg.env.d_max_steps is not None else max(delay_steps)
    env_kwargs = {f.name: getattr(cfg.env, f.name) for f in dataclasses.fields(EnvConf)}
    env_kwargs["d_max_steps"] = int(d_max)
    env_kwargs["reward_weights"] = tuple(env_kwargs["reward_weights"])
    env_config = EnvConfig(**env_kwargs)
    for d in cfg.grid.delays:
        try:
            env_config.delay_steps(d)
        except ValueError as err:
            raise ConfigError(f"grid.delays: {err}") from None
    agent_kwargs = {f.name: getattr(cfg.agent, f.name) for f in dataclasses.fields(AgentConf) if f.name != "name"}
    agent_kwargs["hidden"] = tuple(int(h) for h in agent_kwargs["hidden"])
    agent = DQNConfig(**agent_kwargs)
    if env_config.episode_steps % agent.train_every:
        raise ConfigError(
            f"agent.train_every: must divide env.episode_steps ({env_config.episode_steps}), got {agent.train_every}"
        )
    return env_config, agent
