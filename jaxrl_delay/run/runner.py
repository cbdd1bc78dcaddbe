"""The main job in named stages: prepare, train, evaluate, baselines, assemble, write.

Every env runs through these stages: the structural env (``env=structural``), any gymnax env
(``env=gymnax``) and a benchmark building (``env=building``). What only the structural env offers
(the uncontrolled structure, the LQR rows, the tuned LQR and the clairvoyant bound) runs where the
experiment is structural; what only a building offers (the benchmark's J criteria on held-out
records, beside LQG and full-state LQR) runs where it is a building (:func:`benchmark_criteria`).
The validated abstention runs on both.

:func:`run_experiment` runs them in order; each stage is a function that a test can call in
process:

1. :func:`prepare`: validate and build everything (no compile yet), write the resolved config.
2. :func:`train`: the chunked training loop; after every chunk, the callbacks (NaN check,
   evaluation for best-of, experiment tracking, checkpoint, progress) see a :class:`Chunk`.
3. :func:`final_evaluation`: the final greedy policies on every record, the uncontrolled
   structure, best of training and its chance level; :func:`calibrate_abstention`: with
   ``agent.abstain_margins``, the final policies with a validated abstention margin.
4. :func:`baselines`: LQR with and without its delay predictor.
5. :func:`assemble_results`: one JSON-able dict.
6. :func:`write_outputs`: learning curves, figure data and, last, ``results.json``.

Tables and figures are drawn from those files by :mod:`jaxrl_delay.analysis.report` (the command
line does both). A folder that already holds ``results.json`` is finished: it is never recomputed
or overwritten. A folder with a checkpoint resumes from it, and because every chunk is a pure
function of its inputs, ends with the same numbers as an uninterrupted run. Chunk sizes and the
checkpoint period are progress settings: evaluation points are fixed in slots
(``eval.every_episodes``), so neither changes a number.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import platform
import sys
import time
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from omegaconf import OmegaConf

from .. import stats
from ..baselines import lqr
from ..baselines.bounds import clairvoyant_bound, score_lqr, tuned_lqr
from ..envs.structural import make_params
from ..files import write_text_atomic
from ..learn.trainer import make_batched, pad_runs, padded_run_count, run_key
from . import checkpoint, evaluate, outputs, results_table
from .config import is_building, is_structural
from .experiment import Experiment, build, validation_windows
from .tracking import open_tracker

CHECKPOINT = "checkpoint.ckpt"
RESULTS = "results.json"


class TrainingDiverged(RuntimeError):
    pass


@dataclasses.dataclass
class Prepared:
    """Everything built before training: the experiment, its compiled-on-first-call programs."""

    cfg: object
    exp: Experiment
    out_dir: Path
    fingerprint: str
    devices: list
    run_params: object  # padded to a multiple of the device count
    init: Callable
    chunk: Callable
    metrics_fn: Callable  # metrics(q_params, env_params, index) of the greedy policies at evaluation ``index``
    final_metrics_fn: Callable  # the same, for the final evaluation
    histories_fn: Callable | None  # structural: the greedy policies' response histories
    abstaining_fn: Callable | None  # metrics(q_params, margin, env_params) of the abstaining policy (with margins)

    @property
    def n_runs(self) -> int:
        return len(self.exp.runs)


@dataclasses.dataclass
class Training:
    """Training progress, carried from chunk to chunk (and through a checkpoint)."""

    state: object
    history: dict
    episodes_done: int = 0
    chunks_done: int = 0
    compile_s: float | None = None
    steps_timed: int = 0
    time_timed: float = 0.0
    checkpoint_bytes: int = 0
    checkpoint_write_s: float = 0.0


@dataclasses.dataclass(frozen=True)
class Chunk:
    first_episode: int
    n_episodes: int
    metrics: dict  # host arrays (runs, n_episodes)
    seconds: float


# Keys that act only after training, so a finished run's checkpoint resumes under new ones: the
# abstention's (calibrate_abstention chooses the margins again) and a building's held-out records
# (scored again; a building trains on synthetic motions only).
AFTER_TRAINING_KEYS = {"agent": ("abstain_margins", "validation_motions", "validation_intensities"),
                       "env": ("records", "intensities", "records_folder")}


def _fingerprint(cfg: dict) -> str:
    """What must match for a checkpoint to be resumed: everything but output-only keys and the
    :data:`AFTER_TRAINING_KEYS`."""
    data = {k: v for k, v in cfg.items() if k not in ("figures", "resume", "paper_reference", "tracking")}
    for group, keys in AFTER_TRAINING_KEYS.items():
        if isinstance(data.get(group), dict):
            data[group] = {k: v for k, v in data[group].items() if k not in keys}
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _fmt_time(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{(s % 3600) // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _git_commit() -> str | None:
    import subprocess

    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True,
                             text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:  # not a git checkout (an installed copy)
        return None
    return out.stdout.strip() or None


def _versions(devices) -> dict:
    """The run's provenance: versions, devices, CPU, git commit and date (written to versions.json)."""
    import datetime

    import flax
    import optax

    return {"python": sys.version.split()[0], "platform": platform.platform(), "jax": jax.__version__,
            "flax": flax.__version__, "optax": optax.__version__, "numpy": np.__version__,
            "backend": jax.default_backend(), "devices": [str(d) for d in devices], "cpu": _cpu_model(),
            "git_commit": _git_commit(), "date_utc": datetime.datetime.now(datetime.timezone.utc).isoformat()}


def _append(history: dict, key: str, values) -> None:
    history[key] = np.concatenate([history[key], values], axis=1) if key in history else values


# ----------------------------------------------------------------------------- 1. prepare


def prepare(cfg, out_dir) -> Prepared:
    """Validate and build (every check happens here, before any compile); write the resolved config."""
    out_dir = Path(out_dir)
    exp = build_experiment(cfg)
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg_dict = OmegaConf.to_container(OmegaConf.structured(cfg), resolve=True)
    write_text_atomic(out_dir / "config_resolved.yaml", OmegaConf.to_yaml(OmegaConf.create(cfg_dict)))
    devices = jax.local_devices()
    if cfg.train.devices is not None:
        devices = devices[: cfg.train.devices]
    write_text_atomic(out_dir / "versions.json", json.dumps(_versions(devices), indent=2))
    run_params, _ = pad_runs(exp.run_params, padded_run_count(len(exp.runs), len(devices)))
    init, chunk = make_batched(exp.train_spec, devices)
    greedy = exp.train_spec.learner.greedy
    metrics_fn, final_metrics_fn = exp.make_evaluators(greedy)
    histories_fn = abstaining_fn = None
    if exp.kind == "structural":
        histories_fn = evaluate.make_evaluator(exp.env, greedy)[1]
        if cfg.agent.abstain_margins:
            learner = exp.train_spec.learner
            abstaining = getattr(learner, "abstaining", None) or evaluate.dqn_abstaining(
                exp.train_spec.network, zero_force_action(exp))
            abstaining_fn = evaluate.make_abstaining_evaluator(exp.env, abstaining)
    elif exp.kind == "building" and cfg.agent.abstain_margins:
        from .building_experiment import make_abstaining_evaluator

        abstaining_fn = make_abstaining_evaluator(exp.env, exp.train_spec.learner.abstaining)
    return Prepared(cfg, exp, out_dir, _fingerprint(cfg_dict), devices, run_params, init, chunk, metrics_fn,
                    final_metrics_fn, histories_fn, abstaining_fn)


def build_experiment(cfg):
    """The experiment of ``cfg``'s env: :func:`experiment.build` (structural) or
    :func:`gymnax_experiment.build`; every check happens here, before any compile."""
    if is_structural(cfg):
        return build(cfg)
    if is_building(cfg):
        from .building_experiment import build as build_building

        return build_building(cfg)
    from .gymnax_experiment import build as build_gymnax

    return build_gymnax(cfg)


def zero_force_action(exp: Experiment) -> int:
    """The action whose force level is closest to zero: what an abstaining policy does instead."""
    return int(np.argmin(np.abs(exp.env_config.levels)))


def start_training(prep: Prepared, log=print) -> Training:
    """A fresh training state, or the one in the folder's checkpoint (``resume``)."""
    state = prep.init(prep.run_params)
    path = prep.out_dir / CHECKPOINT
    if not (path.exists() and prep.cfg.resume):
        return Training(state=state, history={})
    restored, meta, history = checkpoint.load(path, state)
    if meta.get("fingerprint") != prep.fingerprint:
        raise RuntimeError(
            f"{path} was written by a different config (fingerprint {meta.get('fingerprint')} != {prep.fingerprint}); "
            "use a new output folder, or delete the checkpoint to start over")
    state = jax.device_put(restored, jax.tree.map(lambda x: x.sharding, state))
    log(f"resumed from {path} at {prep.exp.slot_name} {meta['episodes_done']}/{prep.exp.n_slots}")
    return Training(state=state, history=history, episodes_done=int(meta["episodes_done"]),
                    chunks_done=int(meta["chunks_done"]))


# ----------------------------------------------------------------------------- 2. train


def next_chunk_length(cfg, episodes_done: int, n_slots: int) -> int:
    """Slots in the next chunk: at most ``train.chunk_episodes``, never past the next
    evaluation point (``eval.every_episodes``) or the end (``n_slots``)."""
    every = cfg.eval.every_episodes
    return min(cfg.train.chunk_episodes, n_slots - episodes_done, every - episodes_done % every)


def train(prep: Prepared, training: Training, callbacks=(), log=print) -> Training:
    """Train chunk by chunk until the budget (``prep.exp.n_slots``); after each chunk, every callback
    is called as ``callback(prep, training, chunk)`` (see :func:`default_callbacks`)."""
    cfg = prep.cfg
    while training.episodes_done < prep.exp.n_slots:
        first = training.episodes_done
        n = next_chunk_length(cfg, first, prep.exp.n_slots)
        t0 = time.time()
        training.state, metrics = prep.chunk(training.state, prep.run_params, first, n)
        metrics = {k: np.asarray(v)[: prep.n_runs] for k, v in jax.device_get(metrics).items()}
        chunk = Chunk(first, n, metrics, time.time() - t0)
        check_finite(prep, training, chunk)
        _count_time(prep, training, chunk)
        for key, values in metrics.items():
            _append(training.history, key, values)
        training.episodes_done += n
        training.chunks_done += 1
        for callback in callbacks:
            callback(prep, training, chunk)
    return training


def _count_time(prep: Prepared, training: Training, chunk: Chunk) -> None:
    if training.compile_s is None:
        training.compile_s = chunk.seconds  # this process's first call includes compilation; not a rate
    else:
        training.steps_timed += chunk.n_episodes * prep.exp.slot_steps * prep.n_runs
        training.time_timed += chunk.seconds


def check_finite(prep: Prepared, training: Training, chunk: Chunk) -> None:
    """Stop on a non-finite reward, loss or Q, before anything of the chunk is kept."""
    cfg = prep.cfg
    episodes = np.arange(chunk.first_episode, chunk.first_episode + chunk.n_episodes)
    learning = episodes >= cfg.agent.learning_starts_episodes
    watched = ("mean_reward", "loss", "q_mean") if cfg.agent.updates_per_step > 0 else ("mean_reward",)
    for key in watched:
        mask = np.ones_like(learning) if key == "mean_reward" else learning
        values = chunk.metrics[key][:, mask]
        bad = np.argwhere(~np.isfinite(values))
        if bad.size:
            run_i, ep_i = bad[0]
            raise TrainingDiverged(
                f"training produced a non-finite {key} ({values[run_i, ep_i]}) in run {prep.exp.runs[run_i].label} "
                f"at {prep.exp.slot_name} {episodes[mask][ep_i]}; the last good checkpoint ({prep.out_dir / CHECKPOINT}, "
                f"{prep.exp.slot_name} {training.episodes_done}) is kept. "
                "Try a smaller agent.learning_rate, agent.loss=huber or target.scaling=sum.")


def evaluate_greedy(prep: Prepared, training: Training, chunk: Chunk) -> None:
    """At every evaluation point: the greedy policies on the training record, or on the evaluation
    episodes of evaluation ``index`` (for best-of)."""
    done = training.episodes_done
    if done % prep.cfg.eval.every_episodes and done != prep.exp.n_slots:
        return
    index = len(training.history.get("eval_episode", ()))
    ev = prep.metrics_fn(training.state.learner.params, prep.run_params.env, index)
    for key in prep.exp.eval_keys:
        _append(training.history, f"eval_{key}", np.asarray(ev[key])[: prep.n_runs, None])
    training.history["eval_episode"] = np.append(training.history.get("eval_episode", np.zeros(0)), done)


def save_checkpoint(prep: Prepared, training: Training, chunk: Chunk) -> None:
    if training.chunks_done % prep.cfg.train.checkpoint_every_chunks and training.episodes_done != prep.exp.n_slots:
        return
    t0 = time.time()
    meta = {"episodes_done": training.episodes_done, "chunks_done": training.chunks_done,
            "fingerprint": prep.fingerprint}
    training.checkpoint_bytes = checkpoint.save(prep.out_dir / CHECKPOINT, training.state, meta, training.history)
    training.checkpoint_write_s = time.time() - t0


def progress(log):
    def report(prep: Prepared, training: Training, chunk: Chunk) -> None:
        total, steps = prep.exp.n_slots, prep.exp.slot_steps
        if training.time_timed > 0:
            rate = training.steps_timed / training.time_timed
            eta = (total - training.episodes_done) * steps * prep.n_runs / rate
            speed = f"{rate:,.0f} env-steps/s | ETA {_fmt_time(eta)}"
        else:
            speed = f"first chunk incl. compilation {chunk.seconds:.1f} s"
        slots = "episodes" if prep.exp.kind == "structural" else f"{prep.exp.slot_name}s of {steps} steps"
        log(f"[{training.episodes_done}/{total} {slots}] {speed} | mean reward "
            f"{chunk.metrics['mean_reward'][:, -1].mean():.3f} | checkpoint {training.checkpoint_bytes / 1e6:,.0f} MB "
            f"in {training.checkpoint_write_s:.1f} s")

    return report


def default_callbacks(tracker, log=print) -> list:
    """Evaluation, tracking, checkpoint, progress: in that order (the checkpoint holds the
    chunk's evaluation; the NaN check runs before any of them, inside :func:`train`)."""
    def track(prep, training, chunk):
        tracker.log_chunk(chunk.first_episode, chunk.metrics)

    return [evaluate_greedy, track, save_checkpoint, progress(log)]


# ----------------------------------------------------------------------------- 3. evaluate


def _untrained_params(exp: Experiment, seeds, k: int):
    """k freshly initialised networks per run, keyed apart from the training init."""
    learner, obs_size = exp.train_spec.learner, exp.env.observation_size

    def init(seed, j):
        return learner.init_params(jax.random.fold_in(run_key(seed, 0, 99), j), obs_size)

    return jax.jit(jax.vmap(jax.vmap(init, in_axes=(None, 0)), in_axes=(0, None)))(seeds, jnp.arange(k))


def training_record_name(exp: Experiment) -> str:
    """The training record's key in ``results["evaluations"]`` (always the first)."""
    return exp.motion.name or "training motion"


GYMNAX_RECORD = "eval_episodes"  # a gymnax env's evaluation set: greedy episodes on keys every run shares


def record_params(prep: Prepared) -> dict:
    """``{record: (protocol, batched env params, {delay: env params})}``, the training record first.
    Held-out records keep the training normalisers: the policy must not see the test record's peaks.
    A gymnax env has one evaluation set, its greedy episodes (no per-delay params: ``None``)."""
    exp = prep.exp
    if exp.kind == "building":  # its held-out records are scored by benchmark_criteria
        return {exp.motion.name or "synthetic reference": ("training_reference", prep.run_params.env, None)}
    if exp.kind != "structural":
        return {GYMNAX_RECORD: ("in_distribution", prep.run_params.env, None)}
    reference = training_record_name(exp)
    protocol = "in_sample" if exp.train_spec.episode_params is None else "training_reference"
    out = {reference: (protocol, prep.run_params.env, exp.env_params)}
    for name, motion in exp.eval_motions.items():
        per_delay = {d: make_params(exp.structure, motion, exp.env_config, d).replace(
            obs_scale=p.obs_scale, response_max=p.response_max, base_gain=p.base_gain)
            for d, p in exp.env_params.items()}
        stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *[per_delay[r.delay_s] for r in exp.runs])
        out[name] = ("held_out", pad_runs(stacked, prep.run_params.seed.shape[0])[0], per_delay)
    return out


def final_evaluation(prep: Prepared, training: Training, records: dict) -> dict:
    """Final greedy policies (and, for the structural env, the uncontrolled structure) on every
    record; best of training (selected on the training record's ``exp.selection`` metric: the peak
    displacement, or a gymnax env's return) and its chance level."""
    exp, n = prep.exp, prep.n_runs
    params = training.state.learner.params
    evaluations = {}
    for record, (protocol, env_batch, per_delay) in records.items():
        final = {k: np.asarray(v)[:n] for k, v in prep.final_metrics_fn(params, env_batch, None).items()}
        evaluations[record] = {"protocol": protocol, "final": final}
        if exp.kind == "structural":
            evaluations[record]["uncontrolled"] = evaluate.uncontrolled_metrics(exp.env, next(iter(per_delay.values())))
    reference = next(iter(records))
    history = training.history
    block = evaluations[reference]
    key, higher = exp.selection
    selection = np.asarray(history[f"eval_{key}"])
    _, best_idx = stats.best_of(selection, axis=1, higher_is_better=higher)
    best_keys = [k for k in exp.eval_keys if k != "mean_reward"]  # the reward is not a result
    block["best"] = {k: np.asarray(history[f"eval_{k}"])[np.arange(n), best_idx] for k in best_keys}
    block["best_selected_on"] = reference
    block["best_episode"] = np.asarray(history["eval_episode"])[best_idx]
    if prep.cfg.eval.chance_level:
        block["chance"] = chance_level(prep, selection.shape[1])
    return evaluations


def chance_level(prep: Prepared, k: int) -> dict:
    """The best-of selection applied to k *different* untrained networks per run, as many as there
    were evaluations: network j is scored as the trained one was at evaluation j (on its keys)."""
    exp, n = prep.exp, prep.n_runs
    padded = prep.run_params.seed.shape[0]
    seeds = jnp.asarray([r.seed for r in exp.runs] + [exp.runs[-1].seed] * (padded - n), jnp.uint32)
    untrained = _untrained_params(exp, seeds, k)
    scores = {}
    for j in range(k):
        ev = prep.metrics_fn(jax.tree.map(lambda x: x[:, j], untrained), prep.run_params.env, j)
        for key, v in ev.items():
            scores.setdefault(key, []).append(np.asarray(v)[:n])
    scores = {key: np.stack(v, axis=1) for key, v in scores.items()}
    key, higher = exp.selection
    _, chance_idx = stats.best_of(scores[key], axis=1, higher_is_better=higher)
    return {key: v[np.arange(n), chance_idx] for key, v in scores.items()}


def calibrate_abstention(prep: Prepared, training: Training, records: dict, evaluations: dict) -> None:
    """With ``agent.abstain_margins``: choose each run's margin on the validation motions, then score
    the final policy with it on every record (the ``calibrated`` column beside ``final``).

    The candidates are "never act" first, then the margins from the largest down, so a tie goes to
    the more cautious one; each is scored on ``agent.validation_motions`` synthetic draws, each
    played at every one of ``agent.validation_intensities`` (:func:`experiment.validation_windows`),
    which no record in ``records`` is: by the mean
    peak-displacement improvement (structural env) or by the benchmark's mean 100 (1 - max(J1, J2))
    (a building, :func:`building_experiment.validation_scores`; its records are scored in
    :func:`benchmark_criteria`). Never acting scores exactly 0, so a run whose every margin does
    harm on validation is switched off; in a residual env never correcting is scored as its base law
    (by rollout), so a run whose every margin does worse than the base law leaves it acting alone.
    """
    agent, exp, n = prep.cfg.agent, prep.exp, prep.n_runs
    if not agent.abstain_margins:
        return
    candidates = np.array([np.inf, *sorted({float(m) for m in agent.abstain_margins}, reverse=True)])
    params = training.state.learner.params
    padded = prep.run_params.seed.shape[0]
    windows = validation_windows(prep.cfg.ground_motion, exp.env_config, agent.validation_motions,
                                 tuple(agent.validation_intensities))
    if exp.kind == "building":
        from .building_experiment import validation_scores

        found = validation_scores(prep.abstaining_fn, params, candidates, windows, prep.run_params.env, n,
                                  residual=exp.env.residual)
        scores = found["validation_score"]
    else:
        scores = _validation_improvement(prep, params, candidates, windows)
        found = {"validation_improvement": scores}
    chosen = np.argmax(scores, axis=1)  # the first maximum: the most cautious of equals
    margin = jnp.asarray(np.concatenate([candidates[chosen], np.full(padded - n, np.inf)]), jnp.float32)
    for record, (_, env_batch, _) in records.items():
        ev = prep.abstaining_fn(params, margin, env_batch)
        evaluations[record]["calibrated"] = {k: np.asarray(v)[:n] for k, v in ev.items()}
    evaluations[next(iter(records))]["calibration"] = {
        "candidates": [None if np.isinf(c) else float(c) for c in candidates],  # None: never act
        "chosen": chosen, **found, "validation_motions": int(agent.validation_motions),
        "validation_intensities": [float(i) for i in agent.validation_intensities]}


def _validation_improvement(prep: Prepared, params, candidates, windows) -> np.ndarray:
    """(runs, candidates): each candidate's mean peak-displacement improvement [%] over the
    structure's uncontrolled peak on the validation windows. Never acting (the first) is 0, but in a
    residual env, where it leaves the base law acting, it is scored as every margin is."""
    exp, n = prep.exp, prep.n_runs
    padded = prep.run_params.seed.shape[0]
    reference = next(iter(exp.env_params.values()))
    scores = np.zeros((n, len(candidates)))
    first = 0 if exp.env_config.residual else 1
    for w in windows:
        unc = evaluate.uncontrolled_metrics(exp.env, reference.replace(ground_windows=w))["peak_displacement"]
        env_batch = prep.run_params.env.replace(ground_windows=jnp.broadcast_to(
            w, (padded,) + w.shape).astype(reference.ground_windows.dtype))
        for c, margin in enumerate(candidates[first:], start=first):
            peak = np.asarray(prep.abstaining_fn(params, jnp.full((padded,), margin, jnp.float32),
                                                 env_batch)["peak_displacement"])[:n]
            scores[:, c] += 100.0 * (1.0 - peak / unc) / len(windows)
    return scores


def chosen_margins(calibration: dict) -> np.ndarray:
    """(runs,) each run's chosen margin from its ``calibration`` block (inf: never act)."""
    candidates = np.array([np.inf if c is None else c for c in calibration["candidates"]], np.float64)
    return candidates[np.asarray(calibration["chosen"], int)]


# ----------------------------------------------------------------------------- 4. baselines


def baselines(prep: Prepared, records: dict) -> dict:
    """``{record: {"lqr": {delay: metrics}, "lqr_no_predictor": ..., "bounds": ...}}``: the LQR rows
    (``eval.lqr``) and, with ``eval.bounds``, the clairvoyant bound and the tuned LQR (see :func:`bounds`);
    the structural env's only."""
    if prep.exp.kind != "structural":
        return {}
    out = lqr_rows(prep, records) if prep.cfg.eval.lqr else {}
    if prep.cfg.eval.bounds:
        for record, block in bounds(prep, records).items():
            out.setdefault(record, {})["bounds"] = block
    return out


def bounds(prep: Prepared, records: dict) -> dict:
    """:func:`experiment_bounds` for the records of :func:`record_params` (the training record first)."""
    return experiment_bounds(prep.exp, list(records))


def experiment_bounds(exp: Experiment, record_names: list[str]) -> dict:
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


# The tuned LQR's two force models: the env's discrete levels (nearest level to the LQR force) and a
# continuous force clipped to the cap (what a continuous learner commands).
TUNED_LQR_FORCES = {"lqr_tuned": "levels", "lqr_tuned_continuous": "continuous"}


def lqr_rows(prep: Prepared, records: dict) -> dict:
    exp = prep.exp
    # The LQR commands what the env's actions can: a force level (discrete) or a clipped force (continuous).
    force = "continuous" if exp.env.action_dim else "levels"
    controller = lqr.make_lqr(exp.structure, exp.env_config, r_weight=prep.cfg.eval.lqr_r_weight, force=force)
    out = {}
    for record, (_, _, per_delay) in records.items():
        for key, predictor in (("lqr", True), ("lqr_no_predictor", False)):
            rows = {}
            for d, p in per_delay.items():
                hist = lqr.lqr_policy_rollout(exp.env, p, controller, predictor=predictor)
                m = evaluate.history_metrics({k: jnp.asarray(v) for k, v in hist.items()}, p.monitored)
                rows[str(d)] = {k: float(v) for k, v in m.items()}
            out.setdefault(record, {})[key] = rows
    return out


def benchmark_criteria(prep: Prepared, training: Training, calibration: dict | None = None) -> dict | None:
    """env=building: the J criteria of every final greedy policy on every held-out record x
    intensity (with a ``calibration`` block, :func:`calibrate_abstention`'s, also of each abstaining
    with its chosen margin: ``calibrated``), the uncontrolled building's, and the LQG and full-state
    LQR rows per delay (:mod:`jaxrl_delay.run.building_experiment`); None for any other env."""
    exp = prep.exp
    if exp.kind != "building":
        return None
    from . import building_experiment

    learner, params = exp.train_spec.learner, training.state.learner.params
    policies = {"final": (learner.greedy, params)}
    if calibration is not None:
        margins = chosen_margins(calibration)  # (runs,), unpadded: the criteria take the first n_runs
        policies["calibrated"] = building_experiment.calibrated_policy(learner.abstaining, params, margins)
    baselines = building_experiment.baseline_responses(exp)  # a residual's switched-off correction is the lqg row
    out = building_experiment.learner_criteria(exp, policies, prep.n_runs, base=baselines[building_experiment.LQG])
    out["baselines"] = building_experiment.baseline_criteria(exp, baselines)
    return out


# ----------------------------------------------------------------------------- 5. assemble


def assemble_results(prep: Prepared, training: Training, evaluations: dict, lqr_rows: dict, timings: dict,
                     criteria: dict | None = None) -> dict:
    exp, cfg = prep.exp, prep.cfg
    for record, rows in lqr_rows.items():
        evaluations[record].update(rows)
    rate = training.steps_timed / training.time_timed if training.time_timed > 0 else float("nan")
    results = {
        "name": cfg.name, "env": exp.env_id, "kind": exp.kind, "delay_unit": exp.delay_unit,
        "episodes": exp.n_slots, "slot_steps": exp.slot_steps, "env_steps": exp.n_slots * exp.slot_steps,
        "n_seeds": len(cfg.grid.seeds), "agent": cfg.agent.name, "learner": str(cfg.agent.learner),
        "observe": str(cfg.agent.observe), "residual_on": cfg.agent.residual_on,
        "best_selected_on": next(iter(evaluations)),
        "eval_slots": np.asarray(training.history["eval_episode"]).astype(int).tolist(),
        "runs": [r.to_json() for r in exp.runs],
        "evaluations": evaluations,
        "filters": {str(d): {"weights": np.asarray(f.weights).tolist(), "after_cut_value": f.after_cut_value,
                             "peak_index": f.peak_index, "start_index": f.start_index}
                    for d, f in exp.filters.items()},
        "timings": {**timings, "compile_s": training.compile_s, "env_steps_per_s": rate,
                    "checkpoint_bytes": training.checkpoint_bytes, "checkpoint_write_s": training.checkpoint_write_s},
    }
    if exp.kind == "structural":
        results.update(structure=exp.structure.name, motion=exp.motion.name, acceleration=cfg.env.acceleration,
                       control_dt=exp.env_config.control_dt)
        if exp.env_config.residual:  # the base law each delay's action corrects [N per m, N per m/s]
            results["residual_base_gains"] = {str(d): np.asarray(p.base_gain).tolist() for d, p in exp.env_params.items()}
    if exp.kind == "building":
        results.update(building=exp.summary(), criteria=criteria, motion=exp.motion.name,
                       control_dt=exp.env_config.control_dt)
    return json.loads(json.dumps(results, default=lambda o: np.asarray(o).tolist()))


# ----------------------------------------------------------------------------- 6. write


def write_outputs(prep: Prepared, training: Training, results: dict) -> None:
    """Learning curves, figure data and the results table (``results.csv``), then ``results.json``
    last: its presence marks the folder finished."""
    outputs.write_learning_curves(prep.out_dir / outputs.LEARNING_CURVES, results["runs"],
                                  {k: v for k, v in training.history.items() if not k.startswith("eval")})
    # A building's figure (the peak drift profile) is drawn from results.json alone: no figure data.
    if prep.cfg.figures and prep.exp.kind != "building":
        outputs.write_figure_data(prep.out_dir / outputs.FIGURE_DATA, prep, training)
    write_text_atomic(prep.out_dir / results_table.RESULTS_CSV, results_table.csv_text(results_table.rows(results)))
    write_text_atomic(prep.out_dir / RESULTS, json.dumps(results))


def run_experiment(cfg, out_dir, log=print, callbacks=None) -> dict:
    """Run (or resume, or return the finished results of) the experiment ``cfg`` in ``out_dir``.

    ``callbacks``: the per-chunk callbacks (default: :func:`default_callbacks`)."""
    done_file = Path(out_dir) / RESULTS
    if done_file.exists():
        log(f"{out_dir} already holds finished results ({RESULTS}); not recomputed.")
        return results_table.load_results(done_file)
    t_start = time.time()
    prep = prepare(cfg, out_dir)
    exp = prep.exp
    log(f"jaxrl_delay: {cfg.name}: {prep.n_runs} runs ({len(cfg.agent.methods)} methods x {len(cfg.grid.delays)} "
        f"delays x {len(cfg.grid.seeds)} seeds) on {len(prep.devices)} {jax.default_backend()} device(s); "
        f"{exp.describe()}")
    training = start_training(prep, log)
    t_train = time.time()
    with open_tracker(exp.tracking, prep.out_dir, [r.label for r in exp.runs],
                      resume_episode=training.episodes_done) as tracker:
        train(prep, training, default_callbacks(tracker, log) if callbacks is None else callbacks, log)
    train_s, t_eval = time.time() - t_train, time.time()
    records = record_params(prep)
    evaluations = final_evaluation(prep, training, records)
    calibrate_abstention(prep, training, records, evaluations)
    lqr_rows = baselines(prep, records)
    criteria = benchmark_criteria(prep, training, evaluations[next(iter(evaluations))].get("calibration"))
    timings = {"train_s": train_s, "eval_s": time.time() - t_eval, "total_s": time.time() - t_start}
    results = assemble_results(prep, training, evaluations, lqr_rows, timings, criteria)
    write_outputs(prep, training, results)
    log(f"results: {prep.out_dir / RESULTS} ({_fmt_time(timings['total_s'])} in all)")
    return results
