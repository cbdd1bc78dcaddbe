"""The main job in named stages: prepare, train, evaluate, reference rows, assemble, write.

Every env family runs through these stages; the runner knows an experiment only through its
protocol (:class:`jaxrl_delay.run.contract.Experiment`), built by the family registered for the
env config's type (:func:`jaxrl_delay.run.families.build_experiment`). :func:`run_experiment`
runs them in order; each stage is a function that a test can call in process:

1. :func:`prepare`: validate and build everything (no compile yet), write the resolved config and
   the provenance (``versions.json``).
2. :func:`train`: the chunked training loop; after every chunk, the callbacks (NaN check,
   evaluation for best-of, experiment tracking, checkpoint, progress) see a :class:`Chunk`.
3. :func:`final_evaluation`: the final greedy policies on every evaluation set, best of training
   and its chance level; :func:`calibrate_abstention`: with ``abstain.margins``, the final
   policies with a validated abstention margin.
4. the experiment's reference rows (uncontrolled, LQR, bounds) and its own extra results.
5. :func:`assemble_results`: one JSON-able dict.
6. :func:`write_outputs`: learning curves, figure data, ``results.csv`` and, last, ``results.json``.

Tables and figures are drawn from those files by :mod:`jaxrl_delay.analysis.report` (the command
line does both). A folder that already holds ``results.json`` is finished: it is never recomputed
or overwritten. A folder with a checkpoint resumes from it, and because every chunk is a pure
function of its inputs, ends with the same numbers as an uninterrupted run. Chunk sizes and the
checkpoint period are progress settings: evaluation points are fixed in slots
(``eval.every_slots``), so neither changes a number.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from omegaconf import OmegaConf

from .. import stats
from ..files import write_text_atomic
from ..learn.trainer import make_batched, pad_runs, padded_run_count, run_key
from . import checkpoint, config, outputs, provenance, results_table
from .contract import Experiment
from .families import build_experiment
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
AFTER_TRAINING_KEYS = {"abstain": ("margins", "validation_motions", "validation_intensities"),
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
    write_text_atomic(out_dir / "versions.json", json.dumps(provenance.versions(devices), indent=2))
    run_params, _ = pad_runs(exp.run_params, padded_run_count(len(exp.runs), len(devices)))
    init, chunk = make_batched(exp.train_spec, devices)
    metrics_fn, final_metrics_fn = exp.make_evaluators(exp.train_spec.learner.greedy)
    abstaining_fn = exp.make_abstaining_evaluator() if cfg.abstain.margins else None
    return Prepared(cfg, exp, out_dir, _fingerprint(cfg_dict), devices, run_params, init, chunk, metrics_fn,
                    final_metrics_fn, abstaining_fn)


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
    """Slots in the next chunk: at most ``train.chunk_slots``, never past the next
    evaluation point (``eval.every_slots``) or the end (``n_slots``)."""
    every = cfg.eval.every_slots
    return min(cfg.train.chunk_slots, n_slots - episodes_done, every - episodes_done % every)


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
    learning = episodes >= cfg.agent.learning_starts_slots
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
    if done % prep.cfg.eval.every_slots and done != prep.exp.n_slots:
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
        log(f"[{training.episodes_done}/{total} {prep.exp.slot_name}s of {steps} steps] {speed} | mean reward "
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


def record_params(prep: Prepared) -> dict:
    """``{name: EvalSet(protocol, batched env params, per-delay env params)}`` of the final
    evaluation, the one best of training is selected on first (:meth:`Experiment.eval_sets`)."""
    return prep.exp.eval_sets(prep.run_params)


def final_evaluation(prep: Prepared, training: Training, records: dict) -> dict:
    """Final greedy policies on every evaluation set; best of training (selected on the first set's
    ``exp.selection`` metric) and its chance level."""
    exp, n = prep.exp, prep.n_runs
    params = training.state.learner.params
    evaluations = {}
    for record, (protocol, env_batch, _) in records.items():
        final = {k: np.asarray(v)[:n] for k, v in prep.final_metrics_fn(params, env_batch, None).items()}
        evaluations[record] = {"protocol": protocol, "final": final}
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
    """With ``abstain.margins``: choose each run's margin on the validation motions, then score
    the final policy with it on every record (the ``calibrated`` column beside ``final``).

    The candidates are "never act" first, then the margins from the largest down, so a tie goes to
    the more cautious one; each is scored on ``abstain.validation_motions`` synthetic draws, each
    played at every one of ``abstain.validation_intensities``
    (:func:`jaxrl_delay.run.episodes.validation_windows`), which no record in ``records`` is, by the
    experiment's own score (:meth:`Experiment.validation_scores`). Never acting scores exactly 0, so
    a run whose every margin does harm on validation is switched off; in a residual env never
    correcting is scored as its base law (by rollout), so a run whose every margin does worse than
    the base law leaves it acting alone.
    """
    abstain, exp, n = prep.cfg.abstain, prep.exp, prep.n_runs
    if not abstain.margins:
        return
    candidates = np.array([np.inf, *sorted({float(m) for m in abstain.margins}, reverse=True)])
    params = training.state.learner.params
    padded = prep.run_params.seed.shape[0]
    found = exp.validation_scores(prep.abstaining_fn, params, candidates, prep.run_params)
    chosen = np.argmax(next(iter(found.values())), axis=1)  # the first maximum: the most cautious of equals
    margin = jnp.asarray(np.concatenate([candidates[chosen], np.full(padded - n, np.inf)]), jnp.float32)
    for record, (_, env_batch, _) in records.items():
        ev = prep.abstaining_fn(params, margin, env_batch)
        evaluations[record]["calibrated"] = {k: np.asarray(v)[:n] for k, v in ev.items()}
    evaluations[next(iter(records))]["calibration"] = {
        "candidates": [None if np.isinf(c) else float(c) for c in candidates],  # None: never act
        "chosen": chosen, **found, "validation_motions": int(abstain.validation_motions),
        "validation_intensities": [float(i) for i in abstain.validation_intensities]}


# ----------------------------------------------------------------------------- 5. assemble


def assemble_results(prep: Prepared, training: Training, evaluations: dict, reference_rows: dict, timings: dict,
                     extra: dict) -> dict:
    """One JSON-able dict: the config's summary, the runs, every evaluation set's blocks beside its
    ``reference_rows``, the filters, the timings, then the experiment's ``extra`` results."""
    exp, cfg = prep.exp, prep.cfg
    for record, rows in reference_rows.items():
        evaluations[record].update(rows)
    rate = training.steps_timed / training.time_timed if training.time_timed > 0 else float("nan")
    results = {
        "name": cfg.name, "env": exp.env_id, "kind": exp.family, "delay_unit": exp.delay_unit,
        "episodes": exp.n_slots, "slot_steps": exp.slot_steps, "env_steps": exp.n_slots * exp.slot_steps,
        "n_seeds": len(cfg.grid.seeds), "agent": config.agent_label(cfg), "learner": str(cfg.agent.learner),
        "observe": str(cfg.observe), "residual_base": exp.residual_base,
        "best_selected_on": next(iter(evaluations)),
        "eval_slots": np.asarray(training.history["eval_episode"]).astype(int).tolist(),
        "runs": [r.to_json() for r in exp.runs],
        "evaluations": evaluations,
        "filters": {str(d): {"weights": np.asarray(f.weights).tolist(), "after_cut_value": f.after_cut_value,
                             "peak_index": f.peak_index, "start_index": f.start_index}
                    for d, f in exp.filters.items()},
        "timings": {**timings, "compile_s": training.compile_s, "env_steps_per_s": rate,
                    "checkpoint_bytes": training.checkpoint_bytes, "checkpoint_write_s": training.checkpoint_write_s},
        **extra,
    }
    return json.loads(json.dumps(results, default=lambda o: np.asarray(o).tolist()))


# ----------------------------------------------------------------------------- 6. write


def write_outputs(prep: Prepared, training: Training, results: dict) -> None:
    """Learning curves, figure data and the results table (``results.csv``), then ``results.json``
    last: its presence marks the folder finished."""
    outputs.write_learning_curves(prep.out_dir / outputs.LEARNING_CURVES, results["runs"],
                                  {k: v for k, v in training.history.items() if not k.startswith("eval")})
    arrays = prep.exp.figure_data(training.state.learner.params, prep.run_params, training.history) \
        if prep.cfg.figures else None
    if arrays is not None:
        outputs.write_figure_data(prep.out_dir / outputs.FIGURE_DATA, arrays)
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
    log(f"jaxrl_delay: {cfg.name}: {prep.n_runs} runs ({len(cfg.methods.names)} methods x {len(cfg.grid.delays)} "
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
    references = exp.reference_rows(records)
    extra = exp.extra_results(training.state.learner.params, evaluations[next(iter(evaluations))].get("calibration"))
    timings = {"train_s": train_s, "eval_s": time.time() - t_eval, "total_s": time.time() - t_start}
    results = assemble_results(prep, training, evaluations, references, timings, extra)
    write_outputs(prep, training, results)
    log(f"results: {prep.out_dir / RESULTS} ({_fmt_time(timings['total_s'])} in all)")
    return results
