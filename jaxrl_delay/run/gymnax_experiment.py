"""``env=gymnax``: the run grid on any gymnax env with action delays, discrete (DQN) or Box (TD3, SAC).

The env is ``jd.DelayedAction(gymnax.make(env.id), d_max=max(grid.delays), noop_action)``: the
action chosen at t acts at t + delay; until then the noops act in turn (``env.noop_action``: one
action or a list; the default, null, is the zero action of a Box env and ``[0, 1]`` for a discrete
env, which alternates CartPole's pushes, since CartPole has no noop). ``observe=pending``
appends the actions in flight (the augmented state, the standard delay-aware baseline): one-hot for
a discrete env, scaled by the box's bound for a Box env. A Box env's learner acts in [-1, 1] and the
env's :class:`GymnaxTask` maps that onto the box. Training plays segments of ``env.segment_steps`` env steps with episodes
restarting inside them (:class:`jaxrl_delay.learn.trainer.TrainSpec`), so the budget is exact in
env steps whatever the episodes' lengths.

The methods are the same data as the structural env's (:func:`jaxrl_delay.run.contract.method_spec`). The
filtered method uses the reward response filter measured from the env
(:func:`jaxrl_delay.envs.measured_filter.measured_filter`): ``env.filter.source=shifted`` (the
default) measures it once without delay and shifts it by each delay (the delay line is a pure
shift); ``measured`` measures it at every delay. Under random play the delayed measurement sees an
action only if both probe rollouts outlive the delay, and a random CartPole episode lasts about 20
steps, so at 10 and 20 steps of delay it sees nothing.

Evaluation plays greedy episodes with keys shared by every run (common random numbers: paired
comparisons see the same start states): evaluation ``c`` during training uses the keys
:func:`eval_key` (c), the final evaluation ``eval_key(None)``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..envs.contract import action_dim_of
from ..envs.response_filter import FilterWeights
from ..learn.trainer import RunParams, TrainSpec
from .config import (Config, ConfigError, FilterSource, budget_slots, require, validate_common,
                     validate_gymnax_grid)
from .contract import EvalSet, Run, build_grid
from .tracking import TrackingConfig

EVAL_SEED = 2023  # the evaluation keys' root (shared by every run and method)
EVAL_KEYS = ("return",)
EVAL_SET = "eval_episodes"  # the evaluation set: greedy episodes on keys every run shares


DISCRETE_NOOPS = [0, 1]  # env.noop_action=null on a discrete env: alternate actions 0 and 1 (CartPole's pushes)


def noop_actions(noop_action) -> list:
    """``env.noop_action`` of a discrete env as the list of noops that act in turn (one action: a
    list of one; null: :data:`DISCRETE_NOOPS`)."""
    if noop_action is None:
        return list(DISCRETE_NOOPS)
    return list(noop_action) if isinstance(noop_action, (list, tuple)) else [noop_action]


def box_noop(noop_action, space) -> np.ndarray:
    """``env.noop_action`` of a Box env, in the env's units (null: the zero action)."""
    if noop_action is None:
        return np.zeros(space.shape, np.float32)
    return np.asarray(noop_action, np.float32).reshape(space.shape)


def eval_key(index: int | None):
    """The keys of evaluation ``index`` (the final one: None, whatever the evaluation period)."""
    root = jax.random.PRNGKey(EVAL_SEED)
    return jax.random.fold_in(jax.random.fold_in(root, 1), 0) if index is None else jax.random.fold_in(root, index)


@dataclasses.dataclass
class GymnaxExperiment:
    """Everything one gymnax program trains and evaluates (built by :func:`build`)."""

    cfg: Config
    agent: object  # the learner's config (DQNConfig for a discrete env, TD3Config or SACConfig for a Box env)
    tracking: TrackingConfig
    inner: object  # the gymnax env
    inner_params: object
    wrapped: object  # DelayedAction of it
    task: object  # the GymnaxTask the learner trains in
    runs: list[Run]
    run_params: RunParams
    filters: dict[int, FilterWeights]
    l_max: int
    n_slots: int
    train_spec: TrainSpec

    family = "gymnax"
    delay_unit = "steps"
    slot_name = "segment"  # what one slot of the schedules is (env.segment_steps env steps)
    eval_keys = EVAL_KEYS
    selection = ("return", True)  # best of training: the highest greedy return
    residual_base = None  # a residual corrects a structural base controller

    @property
    def env(self):
        return self.task

    @property
    def env_id(self) -> str:
        return self.cfg.env.id

    @property
    def slot_steps(self) -> int:
        return int(self.cfg.env.segment_steps)

    def describe(self) -> str:
        dim = action_dim_of(self.task)
        actions = f"{dim}-d actions in a box" if dim else f"{self.task.n_actions} actions"
        return (f"env {self.env_id} (episode limit {self.task.episode_steps} steps, {actions}, "
                f"{self.task.observation_size} inputs); {self.n_slots} segments of {self.slot_steps} env steps; "
                f"delays in env steps; target length L_max = {self.l_max}")

    def make_evaluators(self, greedy):
        """``(during, final)``: ``fn(params, env_batch, index) -> {"return": (runs,)}``, the mean greedy
        return (``greedy(params, obs)``, the learner's) over ``env.eval_episodes`` (``final_eval_episodes``)
        episodes on the keys of evaluation ``index`` (:func:`eval_key`); every run plays the same keys."""
        during = make_return_evaluator(self.task, greedy, self.cfg.env.eval_episodes)
        final = make_return_evaluator(self.task, greedy, self.cfg.env.final_eval_episodes)
        # The mean over episodes on the host, in NumPy: one summation order whatever XLA fuses.
        return (lambda params, env, index: {"return": np.asarray(during(params, env, eval_key(index))).mean(axis=1)},
                lambda params, env, index=None: {"return": np.asarray(final(params, env, eval_key(None))).mean(axis=1)})

    def make_abstaining_evaluator(self):
        raise ConfigError("abstain.margins: abstention is validated on synthetic motions: env=structural only")

    def eval_sets(self, run_params) -> dict:
        return {EVAL_SET: EvalSet("in_distribution", run_params.env, None)}

    def reference_rows(self, eval_sets) -> dict:
        return {}  # no model-based reference for a gymnax env

    def validation_scores(self, abstaining, params, candidates, run_params) -> dict:
        raise ConfigError("abstain.margins: abstention is validated on synthetic motions: env=structural only")

    def extra_results(self, params, calibration) -> dict:
        return {}

    def figure_data(self, params, run_params, history) -> dict:
        """Every run's per-segment training reward and its greedy return at each evaluation point."""
        return dict(mean_reward=np.asarray(history["mean_reward"]), eval_return=np.asarray(history["eval_return"]),
                    eval_env_steps=np.asarray(history["eval_episode"]) * self.slot_steps)


def make_return_evaluator(task, greedy, episodes: int):
    """``evaluate(params, run_env_params, key) -> (runs, episodes)`` greedy returns
    (``greedy(params, obs)``); every run plays the same ``episodes`` keys (one jitted program over the runs)."""
    steps = task.episode_steps

    def episode(params, env_params, key):
        k_reset, k_steps = jax.random.split(key)
        obs, state = task.reset(k_reset, env_params)

        def body(carry, k):
            state, obs, alive, total = carry
            action = greedy(params, obs)
            obs, state, reward, terminated, truncated, _ = task.step(k, state, action, env_params)
            total = total + jnp.where(alive, reward, 0.0)
            return (state, obs, alive & ~(terminated | truncated), total), None

        carry = (state, obs, jnp.bool_(True), jnp.float32(0.0))
        return jax.lax.scan(body, carry, jax.random.split(k_steps, steps))[0][3]

    def run(params, env_params, key):
        return jax.vmap(lambda k: episode(params, env_params, k))(jax.random.split(key, episodes))

    return jax.jit(jax.vmap(run, in_axes=(0, 0, None)))


def delayed(env_conf, inner, d_max: int, augment: bool):
    """``jd.DelayedAction`` of the env, its noops acting in turn while the line fills."""
    from ..envs.gymnax_delay import DelayedAction

    from gymnax.environments import spaces

    space = inner.action_space(inner.default_params)
    if isinstance(space, spaces.Box):
        return DelayedAction(inner, d_max, noop_action=jnp.asarray(box_noop(env_conf.noop_action, space)),
                             augment=augment)
    return DelayedAction(inner, d_max, noop_action=jnp.asarray(noop_actions(env_conf.noop_action), jnp.int32),
                         augment=augment, noop_cycle=True)


def validate_env(cfg: Config):
    """Refuse an impossible gymnax config before anything compiles; returns ``(inner, params, n_actions)``."""
    try:
        import gymnax
        from gymnax.environments import spaces
    except ImportError:
        raise ConfigError("env: env=gymnax needs gymnax (pip install -e '.[gymnax]')") from None
    e = cfg.env
    require(e.id in gymnax.registered_envs, "env.id", e.id, "must be a registered gymnax env")
    inner, params = gymnax.make(e.id)
    space = inner.action_space(params)
    box = isinstance(space, spaces.Box)
    require(box or isinstance(space, spaces.Discrete), "env.id", e.id,
            f"needs a Discrete or a Box action space, has {type(space).__name__}")
    learner = str(cfg.agent.learner)
    require(box == (learner != "dqn"), "agent.learner", learner,
            f"{e.id} has a {'Box' if box else 'Discrete'} action space: use "
            f"{'agent=td3 or agent=sac' if box else 'a DQN agent (agent=dqn, ...)'}")
    limit = int(params.max_steps_in_episode)
    if box:
        _validate_box(cfg, space)
    else:
        _validate_discrete(cfg, int(space.n))
    validate_gymnax_grid(cfg.grid, limit)
    require(cfg.observe in ("paper", "pending"), "observe", str(cfg.observe),
          "a gymnax env observes paper (the delayed observation) or pending (plus the actions in flight)")
    seg = e.segment_steps
    require(seg >= 1, "env.segment_steps", seg, "must be at least 1")
    require(cfg.agent.train_every >= 1 and seg % cfg.agent.train_every == 0, "agent.train_every",
          cfg.agent.train_every, f"must divide env.segment_steps ({seg})")
    require(e.eval_episodes >= 1, "env.eval_episodes", e.eval_episodes, "must be at least 1")
    require(e.final_eval_episodes >= 1, "env.final_eval_episodes", e.final_eval_episodes, "must be at least 1")
    require(not cfg.eval.records, "eval.records", list(cfg.eval.records), "held-out records are for env=structural")
    require(cfg.residual == "none", "residual", str(cfg.residual),
            "a residual's base controller is the structural env's LQR (env=structural)")
    require(not cfg.abstain.margins, "abstain.margins", list(cfg.abstain.margins),
          "abstention is validated on synthetic motions: env=structural only")
    return inner, params


def _validate_discrete(cfg: Config, n: int):
    e = cfg.env
    noops = noop_actions(e.noop_action)
    require(len(noops) >= 1 and all(isinstance(a, int) and 0 <= a < n for a in noops), "env.noop_action",
            e.noop_action, f"must be an action in [0, {n}) or a list of them")
    f = e.filter
    for key in ("horizon", "n_states", "spacing"):
        require(getattr(f, key) >= 1, f"env.filter.{key}", getattr(f, key), "must be at least 1")
    for key in ("perturbed_action", "first_action"):
        require(0 <= getattr(f, key) < n, f"env.filter.{key}", getattr(f, key), f"must be an action in [0, {n})")


def _validate_box(cfg: Config, space):
    e = cfg.env
    try:
        noop = box_noop(e.noop_action, space)
    except (TypeError, ValueError):
        raise ConfigError(f"env.noop_action: must be null (the zero action) or {space.shape} numbers, "
                          f"got {e.noop_action!r}") from None
    low, high = np.broadcast_to(space.low, space.shape), np.broadcast_to(space.high, space.shape)
    require(bool(np.all((noop >= low) & (noop <= high))), "env.noop_action", e.noop_action,
            f"must lie in the action box [{low.tolist()}, {high.tolist()}]")
    require("filtered" not in cfg.methods.names, "methods.names", [str(m) for m in cfg.methods.names],
            "the measured reward response filter perturbs a discrete action; a Box env trains "
            "one_step, n_step or delay_shifted")


def measure_filters(cfg: Config, wrapped, inner_params) -> dict:
    """The filtered method's filter per delay (see ``env.filter.source``)."""
    from ..envs.gymnax_envs import GymnaxTask
    from ..envs.measured_filter import measured_filter

    f, threshold = cfg.env.filter, cfg.target.filter_threshold
    task = GymnaxTask(wrapped, wrapped.params(0, inner_params))

    def measure(delay):
        try:
            return measured_filter(task, wrapped.params(delay, inner_params), jax.random.PRNGKey(0),
                                   perturbed_action=f.perturbed_action, first_action=f.first_action,
                                   horizon=f.horizon, n_states=f.n_states, spacing=f.spacing, threshold=threshold)
        except ValueError as err:
            reason = str(err).split("; raise the probe length")[0]
            raise ConfigError(f"env.filter: cannot measure the filter of {cfg.env.id} at delay {delay} "
                              f"(env.filter.horizon={f.horizon}, target.filter_threshold={threshold}): {reason}") from None

    delays = [int(d) for d in cfg.grid.delays]
    if f.source == FilterSource.measured:
        return {d: measure(d) for d in delays}
    base = measure(0)
    return {d: FilterWeights(weights=[0.0] * d + list(base.weights), after_cut_value=base.after_cut_value,
                             peak_index=base.peak_index + d, start_index=base.start_index + d,
                             threshold=base.threshold) for d in delays}


def validate(cfg: Config):
    """Every check of an env=gymnax config that needs no filter measurement; returns ``(inner env,
    its params, DQNConfig, TrackingConfig, budget in slots)``."""
    inner, inner_params = validate_env(cfg)
    agent, tracking = validate_common(cfg)
    return inner, inner_params, agent, tracking, budget_slots(cfg, cfg.env.segment_steps)


def build(cfg: Config) -> GymnaxExperiment:
    """Validate ``cfg`` (env=gymnax) and build every run; raises ConfigError naming the key."""
    from ..envs.gymnax_envs import GymnaxTask

    inner, inner_params, agent, tracking, n_slots = validate(cfg)
    delays = [int(d) for d in cfg.grid.delays]
    wrapped = delayed(cfg.env, inner, max(delays), augment=cfg.observe == "pending")
    filters = measure_filters(cfg, delayed(cfg.env, inner, max(delays), augment=False), inner_params) \
        if "filtered" in cfg.methods.names else {}
    env_params = {d: wrapped.params(d, inner_params) for d in delays}
    grid = build_grid(cfg, delays, env_params, {d: d for d in delays}, agent.gamma, filters, "steps")
    task = GymnaxTask(wrapped, wrapped.params(0, inner_params))
    try:
        spec = TrainSpec(env=task, agent=agent, n_episodes=n_slots, segment_steps=int(cfg.env.segment_steps))
    except ValueError as err:  # its own checks (segment length, train_every) before any compile
        raise ConfigError(str(err)) from None
    return GymnaxExperiment(cfg, agent, tracking, inner, inner_params, wrapped, task, grid.runs, grid.run_params,
                            filters, grid.l_max, n_slots, spec)
