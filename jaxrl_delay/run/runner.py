"""The main job: train the run grid in chunks, evaluate, and write results into a folder.

Flow: validate and build (no compile yet) -> train chunk by chunk (progress, NaN check,
greedy evaluation for best-of, atomic checkpoint) -> final evaluation (training record,
held-out records, uncontrolled, LQR, chance level) -> tables, curves and figures.

A folder that already holds ``results.json`` is finished: it is reported and never
recomputed or overwritten. A folder with a checkpoint resumes from it, and because every
chunk is a pure function of its inputs, ends with the same numbers as an uninterrupted run.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from omegaconf import OmegaConf

from ..analysis import report, stats
from ..baselines import lqr
from ..envs.structural import make_params
from ..files import write_text_atomic
from ..learn.trainer import make_batched, pad_runs, run_key
from ..physics.ground_motion import SyntheticMotionSpec
from ..physics.synthetic import WindowSampler
from . import checkpoint, evaluate
from .experiment import Experiment, build, load_eval_motions

CHECKPOINT = "checkpoint.msgpack"
RESULTS = "results.json"


class TrainingDiverged(RuntimeError):
    pass


def _fingerprint(cfg: dict) -> str:
    """What must match for a checkpoint to be resumed (everything but output-only keys)."""
    data = {k: v for k, v in cfg.items() if k not in ("figures", "resume", "paper_reference")}
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _fmt_time(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{(s % 3600) // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def _versions(devices) -> dict:
    import flax
    import optax

    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "jax": jax.__version__,
        "flax": flax.__version__,
        "optax": optax.__version__,
        "numpy": np.__version__,
        "backend": jax.default_backend(),
        "devices": [str(d) for d in devices],
    }


def _untrained_params(exp: Experiment, seeds, k: int):
    """k freshly initialised networks per run, keyed apart from the training init."""
    network = exp.train_spec.network
    dummy = jnp.zeros((exp.env.observation_size,), jnp.float32)

    def init(seed, j):
        return network.init(jax.random.fold_in(run_key(seed, 0, 99), j), dummy)

    return jax.jit(jax.vmap(jax.vmap(init, in_axes=(None, 0)), in_axes=(0, None)))(seeds, jnp.arange(k))


def run_experiment(cfg, out_dir, log=print) -> dict:
    """Run (or resume, or report) the experiment described by ``cfg`` in ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    done_file = out_dir / RESULTS
    if done_file.exists():
        log(f"{out_dir} already holds finished results ({RESULTS}); not recomputed. Tables: {out_dir / 'results.md'}")
        return json.loads(done_file.read_text())
    t_start = time.time()
    exp = build(cfg)  # every check happens here, before any compile
    cfg_dict = OmegaConf.to_container(OmegaConf.structured(cfg), resolve=True)
    fingerprint = _fingerprint(cfg_dict)
    write_text_atomic(out_dir / "config_resolved.yaml", OmegaConf.to_yaml(OmegaConf.create(cfg_dict)))

    devices = jax.local_devices()
    if cfg.train.devices is not None:
        devices = devices[: cfg.train.devices]
    write_text_atomic(out_dir / "versions.json", json.dumps(_versions(devices), indent=2))
    n_runs = len(exp.runs)
    run_params, _ = pad_runs(exp.run_params, len(devices))
    init, chunk = make_batched(exp.train_spec, devices)
    network = exp.train_spec.network
    metrics_fn, histories_fn = evaluate.make_evaluator(exp.env, network)
    env_steps = exp.env.episode_steps
    total_episodes = cfg.train.episodes
    chunk_episodes = min(cfg.train.chunk_episodes, total_episodes)

    log(f"jaxrl_delay: {exp.cfg.name}: {n_runs} runs ({len(cfg.grid.methods)} methods x {len(cfg.grid.delays)} delays "
        f"x {len(cfg.grid.seeds)} seeds) on {len(devices)} {jax.default_backend()} device(s); "
        f"structure {exp.structure.name} (T1 = {exp.structure.periods[0]:.3f} s, zeta1 = {exp.structure.damping_ratios[0]:.3f}); "
        f"motion '{exp.motion.name}'; {total_episodes} episodes of {env_steps} steps; filter length L_max = {exp.l_max}")

    state = init(run_params)
    history: dict = {}
    episodes_done = 0
    ckpt_path = out_dir / CHECKPOINT
    if ckpt_path.exists() and cfg.resume:
        state, meta, history = checkpoint.load(ckpt_path, state)
        if meta.get("fingerprint") != fingerprint:
            raise RuntimeError(
                f"{ckpt_path} was written by a different config (fingerprint {meta.get('fingerprint')} != {fingerprint}); "
                "use a new output folder, or delete the checkpoint to start over"
            )
        episodes_done = int(meta["episodes_done"])
        state = jax.device_put(state, jax.tree.map(lambda x: x.sharding, init(run_params)))
        log(f"resumed from {ckpt_path} at episode {episodes_done}/{total_episodes}")

    padded_env = run_params.env  # the reference motion: evaluation and best-of selection use it
    draw_windows = None
    if cfg.ground_motion.source == "synthetic":
        # The generalisation protocol: a fresh synthetic motion for every chunk of episodes, drawn
        # from (seed, first episode of the chunk), so a resumed run draws the same motions.
        sampler = WindowSampler(SyntheticMotionSpec(), exp.env_config.control_dt, env_steps)
        draw_windows = jax.jit(jax.vmap(lambda seed, episode: sampler(run_key(seed, episode, 7)), in_axes=(0, None)))
    t_train = time.time()
    compile_s = None
    chunks_done = episodes_done // chunk_episodes
    steps_timed, time_timed = 0, 0.0
    while episodes_done < total_episodes:
        n = min(chunk_episodes, total_episodes - episodes_done)
        t0 = time.time()
        if draw_windows is not None:
            windows = draw_windows(run_params.seed, jnp.asarray(episodes_done))
            run_params = run_params.replace(env=run_params.env.replace(ground_windows=windows))
        state, metrics = chunk(state, run_params, episodes_done, n)
        metrics = {k: np.asarray(v)[:n_runs] for k, v in jax.device_get(metrics).items()}
        dt = time.time() - t0
        if compile_s is None:
            compile_s = dt  # this process's first call includes compilation; not counted in the rate
        else:
            steps_timed += n * env_steps * n_runs
            time_timed += dt
        learning = np.arange(episodes_done, episodes_done + n) >= cfg.agent.learning_starts_episodes
        watched = ("mean_reward", "loss", "q_mean") if cfg.agent.updates_per_step > 0 else ("mean_reward",)
        for key in watched:
            values = metrics[key][:, learning] if key != "mean_reward" else metrics[key]
            bad = ~np.isfinite(values)
            if bad.any():
                run_i, ep_i = np.argwhere(bad)[0]
                episode = (np.arange(episodes_done, episodes_done + n)[learning] if key != "mean_reward"
                           else np.arange(episodes_done, episodes_done + n))[ep_i]
                raise TrainingDiverged(
                    f"training produced a non-finite {key} ({values[run_i, ep_i]}) in run {exp.runs[run_i].label} "
                    f"at episode {episode}; the last good checkpoint ({ckpt_path}, episode {episodes_done}) is kept. "
                    "Try a smaller agent.learning_rate, agent.loss=huber or target.scaling=sum."
                )
        for k, v in metrics.items():
            history[k] = np.concatenate([history[k], v], axis=1) if k in history else v
        episodes_done += n
        chunks_done += 1
        if chunks_done % cfg.eval.every_chunks == 0 or episodes_done == total_episodes:
            ev = metrics_fn(state.learner.params, padded_env)
            for k in ("peak_displacement", "peak_velocity", "peak_absolute_acceleration", "peak_relative_acceleration",
                      "peak_force", "mean_reward"):
                v = np.asarray(ev[k])[:n_runs, None]
                hk = f"eval_{k}"
                history[hk] = np.concatenate([history[hk], v], axis=1) if hk in history else v
            history["eval_episode"] = np.append(history.get("eval_episode", np.zeros(0)), episodes_done)
        if chunks_done % cfg.train.checkpoint_every_chunks == 0 or episodes_done == total_episodes:
            checkpoint.save(ckpt_path, state, {"episodes_done": episodes_done, "fingerprint": fingerprint},
                            history)
        if time_timed > 0:
            rate = steps_timed / time_timed
            speed = f"{rate:,.0f} env-steps/s | ETA {_fmt_time((total_episodes - episodes_done) * env_steps * n_runs / rate)}"
        else:
            speed = f"first chunk incl. compilation {dt:.1f} s"
        log(f"[{episodes_done}/{total_episodes} episodes] {speed} | mean reward "
            f"{metrics['mean_reward'][:, -1].mean():.3f} | elapsed {_fmt_time(time.time() - t_train)}")
    train_s = time.time() - t_train

    # ------------------------------------------------------------------ final evaluation
    t_eval = time.time()
    acc = cfg.env.acceleration
    params_final = state.learner.params
    evaluations = {}
    reference = exp.motion.name or "training motion"
    motions = {reference: ("in_sample" if draw_windows is None else "training_reference", padded_env)}
    unc_params_by_record = {reference: exp.env_params}
    for name, motion in load_eval_motions(cfg.eval.records).items():
        # Held-out motions keep the training normalisers: the policy must not see the test record's peaks.
        per_delay = {
            d: make_params(exp.structure, motion, exp.env_config, d).replace(
                obs_scale=exp.env_params[d].obs_scale, response_max=exp.env_params[d].response_max)
            for d in exp.env_params
        }
        stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *[per_delay[r.delay_s] for r in exp.runs])
        stacked, _ = pad_runs(stacked, len(devices))
        motions[name] = ("held_out", stacked)
        unc_params_by_record[name] = per_delay
    selection_record = reference
    for record, (protocol, env_batch) in motions.items():
        final = {k: np.asarray(v)[:n_runs] for k, v in metrics_fn(params_final, env_batch).items()}
        first_delay = next(iter(unc_params_by_record[record]))
        unc = evaluate.uncontrolled_metrics(exp.env, unc_params_by_record[record][first_delay])
        block = {"protocol": protocol, "final": final, "uncontrolled": unc}
        evaluations[record] = block
    # Best of training: selected on the training record's peak displacement (lower is better).
    sel = np.asarray(history["eval_peak_displacement"])
    block = evaluations[selection_record]
    _, best_idx = stats.best_of(sel, axis=1, higher_is_better=False)
    block["best"] = {
        k[len("eval_"):]: np.asarray(history[k])[np.arange(n_runs), best_idx]
        for k in history if k.startswith("eval_peak")
    }
    block["best_selected_on"] = selection_record
    block["best_episode"] = np.asarray(history["eval_episode"])[best_idx]
    if cfg.eval.chance_level:
        k = sel.shape[1]
        seeds = jnp.asarray([r.seed for r in exp.runs] + [exp.runs[-1].seed] * (run_params.seed.shape[0] - n_runs),
                            jnp.uint32)
        untrained = _untrained_params(exp, seeds, k)
        scores = {}
        for j in range(k):
            ev = metrics_fn(jax.tree.map(lambda x: x[:, j], untrained), padded_env)
            for key, v in ev.items():
                scores.setdefault(key, []).append(np.asarray(v)[:n_runs])
        scores = {key: np.stack(v, axis=1) for key, v in scores.items()}
        _, chance_idx = stats.best_of(scores["peak_displacement"], axis=1, higher_is_better=False)
        block["chance"] = {key: v[np.arange(n_runs), chance_idx] for key, v in scores.items()}
    if cfg.eval.lqr:
        controller = lqr.make_lqr(exp.structure, exp.env_config, r_weight=cfg.eval.lqr_r_weight)
        for record, per_delay in unc_params_by_record.items():
            for key, predictor in (("lqr", True), ("lqr_no_predictor", False)):
                out = {}
                for d, p in per_delay.items():
                    hist = lqr.lqr_policy_rollout(exp.env, p, controller, predictor=predictor)
                    m = evaluate.history_metrics({k2: jnp.asarray(v) for k2, v in hist.items()}, p.monitored)
                    out[str(d)] = {k2: float(v) for k2, v in m.items()}
                evaluations[record][key] = out
    eval_s = time.time() - t_eval

    runs = [dataclasses.asdict(r) for r in exp.runs]
    rate = steps_timed / time_timed if time_timed > 0 else float("nan")
    results = {
        "name": cfg.name,
        "structure": exp.structure.name,
        "motion": exp.motion.name,
        "acceleration": acc,
        "episodes": total_episodes,
        "n_seeds": len(cfg.grid.seeds),
        "best_selected_on": selection_record,
        "runs": runs,
        "evaluations": evaluations,
        "filters": {str(d): {"weights": f.weights.tolist(), "after_cut_value": f.after_cut_value,
                             "peak_index": f.peak_index, "start_index": f.start_index}
                    for d, f in exp.filters.items()},
        "timings": {"total_s": time.time() - t_start, "train_s": train_s, "eval_s": eval_s,
                    "compile_s": compile_s, "env_steps_per_s": rate},
    }
    results = json.loads(json.dumps(results, default=lambda o: np.asarray(o).tolist()))
    report.write_learning_curves(out_dir / "learning_curves.csv", runs,
                                 {k: v for k, v in history.items() if not k.startswith("eval")})
    report.write_report(out_dir, results)
    if cfg.figures:
        _figures(exp, out_dir, params_final, padded_env, histories_fn, history, runs, n_runs)
    write_text_atomic(out_dir / RESULTS, json.dumps(results))
    log(f"results: {out_dir / 'results.md'} ({_fmt_time(results['timings']['total_s'])} in all)")
    return results


def _figures(exp, out_dir, params, env_batch, histories_fn, history, runs, n_runs):
    report.figure_training_reward(out_dir / "fig_training_reward.png", runs, history)
    if exp.filters:
        report.figure_filters(out_dir / "fig_filters.png",
                              {d: {"weights": f.weights} for d, f in exp.filters.items()}, exp.env_config.control_dt)
    hist = histories_fn(params, env_batch)
    disp = np.asarray(hist["displacement"])[:n_runs, :, exp.structure.monitored]
    # One seed per (method, delay): the median peak, so the figure is typical, not the best.
    controlled = {}
    for method in dict.fromkeys(r["method"] for r in runs):
        for delay in dict.fromkeys(r["delay_s"] for r in runs):
            idx = [i for i, r in enumerate(runs) if r["method"] == method and r["delay_s"] == delay]
            peaks = np.abs(disp[idx]).max(axis=1)
            controlled[(method, delay)] = disp[idx[int(np.argsort(peaks)[len(idx) // 2])]]
    first = next(iter(exp.env_params))
    unc = evaluate.uncontrolled_history(exp.env, exp.env_params[first])["displacement"][:, exp.structure.monitored]
    time_axis = np.arange(1, exp.env.episode_steps + 1) * exp.env_config.control_dt
    report.figure_responses(out_dir / "fig_responses.png", time_axis, unc, controlled)
