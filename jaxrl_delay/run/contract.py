"""The experiment contract: what the runner's stages ask of an env family, and the run grid.

An experiment is everything one program trains and evaluates: its runs (one per method x delay x
seed of ``grid``, built by :func:`build_grid`), their stacked run params, the train spec, the
evaluators of the greedy policies, the evaluation sets, the reference rows beside the learners
(an uncontrolled structure, LQR, bounds) and any results of the family's own (a building's
benchmark criteria). Each env family implements :class:`Experiment` in its own module and is
registered by the type of its env config (:mod:`jaxrl_delay.run.families`); the runner
(:mod:`jaxrl_delay.run.runner`) knows an experiment only through this protocol.

A method is data: each run's :class:`~jaxrl_delay.learn.targets.TargetSpec` comes from its method
name, its delay and (for the filtered method) the reward response filter through that delay.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Callable, NamedTuple, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from ..envs.response_filter import FilterWeights
from ..learn import targets
from ..learn.trainer import RunParams, TrainSpec
from .tracking import TrackingConfig

# metrics(params, env batch, evaluation index) -> {key: (runs,)} of the greedy policies
Evaluator = Callable[..., dict]
# metrics(learner params, margin (runs,), env batch) -> {key: (runs,)} of the abstaining policies
AbstainingEvaluator = Callable[..., dict]


@dataclasses.dataclass(frozen=True)
class Run:
    """One (method, delay, seed) of the grid; ``delay`` is in ``delay_unit`` ("s" for the
    structural env and a building, "steps" for a gymnax env)."""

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


class EvalSet(NamedTuple):
    """One evaluation set of the final evaluation: a record, or a gymnax env's shared episodes."""

    protocol: str  # in_sample | held_out | training_reference | in_distribution
    env_batch: object  # the env params of every run (padded), batched
    per_delay: dict | None  # {delay: env params} where the reference rows need them; else None


class Experiment(Protocol):
    """What the runner's stages use of an experiment (one implementation per env family)."""

    family: str  # written to results.json as "kind", for its readers
    env_id: str
    env: object  # the env the learner trains in (the env contract of jaxrl_delay.envs.contract)
    delay_unit: str  # "s" or "steps"
    slot_name: str  # what one slot of the schedules is: "episode" or "segment"
    slot_steps: int  # env steps per slot
    n_slots: int  # the training budget in slots
    runs: list[Run]
    run_params: RunParams  # stacked over runs
    train_spec: TrainSpec
    tracking: TrackingConfig
    filters: dict[float, FilterWeights]  # the filtered method's filter per delay
    eval_keys: tuple[str, ...]  # the metrics of every evaluation during training
    selection: tuple[str, bool]  # best of training: (metric, higher is better)
    residual_base: str | None  # the base controller a residual action corrects, or None

    def describe(self) -> str:
        """One line on the env and the budget, for the log."""

    def make_evaluators(self, greedy) -> tuple[Evaluator, Evaluator]:
        """``(during, final)``: the greedy policies' metrics at an evaluation point and at the end."""

    def make_abstaining_evaluator(self) -> AbstainingEvaluator:
        """The final policies' metrics when each abstains with its own margin (inf: never act)."""

    def eval_sets(self, run_params: RunParams) -> dict[str, EvalSet]:
        """``{name: EvalSet}`` of the final evaluation, the one best of training is selected on first."""

    def reference_rows(self, eval_sets: dict[str, EvalSet]) -> dict[str, dict]:
        """``{name: {row: metrics}}``: the model-based and uncontrolled rows beside the learners."""

    def validation_scores(self, abstaining: AbstainingEvaluator, params, candidates, run_params: RunParams) -> dict:
        """Each candidate margin's validation score: ``{name: (runs, candidates), ...}``, the score
        that chooses first (higher is better); never on a scored record."""

    def extra_results(self, params, calibration: dict | None) -> dict:
        """The family's own entries of results.json, given the final learner params."""

    def figure_data(self, params, run_params: RunParams, history: dict) -> dict | None:
        """The arrays of ``figure_data.npz``, or None where the family's figures need none."""


def method_spec(method: str, delay_steps: int, conf, gamma: float, flt: FilterWeights | None, l_max: int):
    """The target of ``method`` through ``delay_steps`` (``conf``: the target group)."""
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
    raise ValueError(f"methods.names: unknown method {method!r}")


def method_length(method: str, delay_steps: int, conf, flt: FilterWeights | None) -> int:
    """The rewards ``method``'s target sums through ``delay_steps``."""
    return {
        "one_step": 1,
        "n_step": conf.n_step,
        "delay_shifted": delay_steps + conf.n_step,
        "filtered": flt.length if flt is not None else 1,
    }[method]


class Grid(NamedTuple):
    runs: list[Run]
    run_params: RunParams  # stacked over runs
    l_max: int  # the longest target of any run: the trainer's reward window


def build_grid(cfg, delays: list, env_params: dict, delay_steps: dict, gamma: float, filters: dict,
               delay_unit: str) -> Grid:
    """Every (method, delay, seed) of ``cfg``'s methods x ``delays`` x ``grid.seeds``, in that
    order: ``env_params[d]`` is each delay's env params, ``delay_steps[d]`` the delay in env steps,
    ``filters.get(d)`` the filtered method's filter."""
    methods = [str(m) for m in cfg.methods.names]
    l_max = max(method_length(m, delay_steps[d], cfg.target, filters.get(d)) for m in methods for d in delays)
    runs, params = [], []
    for i, (method, d, seed) in enumerate(itertools.product(methods, delays, cfg.grid.seeds)):
        runs.append(Run(i, method, d, int(seed), delay_unit))
        spec = method_spec(method, delay_steps[d], cfg.target, gamma, filters.get(d), l_max)
        params.append(RunParams(env=env_params[d], target=spec, seed=jnp.asarray(int(seed), jnp.uint32)))
    return Grid(runs, jax.tree.map(lambda *xs: jnp.stack(xs), *params), l_max)


def chosen_margins(calibration: dict):
    """(runs,) each run's chosen margin from its ``calibration`` block (inf: never act)."""
    candidates = np.array([np.inf if c is None else c for c in calibration["candidates"]], np.float64)
    return candidates[np.asarray(calibration["chosen"], int)]
