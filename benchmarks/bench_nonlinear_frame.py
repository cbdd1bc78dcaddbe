"""The yielding 20-story frame: the JAX frame against OpenSees, side by side in one process.

Three modes, on the same model (the benchmark's frame, 474 hinges, Newmark 0.005 s) and the same
ground samples. JAX calls are compiled ahead of time (compile time reported apart), warmed once,
then timed ``--rounds`` times (best and median).

**Default mode: one record over a window** (``--seconds``, 20 s; ``--full``: 100 s):

* ``jax float64 / float32, one record``: :func:`jaxrl_delay.physics.nonlinear_frame.simulate` of one
  record over the window, its peaks included, as one ``jax.jit`` call;
* ``jax float64 / float32, ten records``: the ten cases' grounds (El Centro and Hachinohe x0.5, 1,
  1.5; Northridge and Kobe x0.5, 1), each over the same window, in ONE ``jax.jit(jax.vmap(...))``
  call, and one by one through the single record's executable; the time per record is the total
  over ten;
* ``opensees``: ``tests/opensees_frame.py`` (the test-side reference, imported by path; it needs the
  ``opensees`` extra) on the first record and window, one run: it is the slow side, and it is
  deterministic. Without openseespy the script says why and times JAX only.

It prints the ratios OpenSees / JAX per record (single and vmapped), and the relative difference of
the peak drift ratio, peak absolute acceleration and peak base shear (peaks at the benchmark's
0.01 s outputs; the JAX frame's one-frame base shear doubled, as EvalNLBM.m's is the whole
building's) and the plastic-connection counts, float64 and float32 against OpenSees. Records: with
the benchmark's files (``--benchmark-files DIR``, default ``../shared/data/ohtori`` beside the
repository) the single record is El Centro x1.5 (the frame yields from 2.7 s) and the ten are the
benchmark's cases; without them all are synthetic motions of the same length (filtered noise with
the PGA of El Centro x1.5): the output says which. A record shorter than the window is zero-padded.

**``--ten-cases``: the ten cases over their own t_f** (8 of 100 s, Kobe's 2 of 180 s; the benchmark's
files are required, the script refuses without them), uncontrolled, float64 and float32:

* JAX as :func:`jaxrl_delay.baselines.nonlinear_sample.evaluate_ten_cases` runs the frame: one
  ``jax.jit(jax.vmap(simulate))`` call per duration group (``case_ground``'s grounds), and the ten
  one by one through the single-record executable of each length; the ten-case time is the sum of
  the groups' best rounds (``--rounds``, default 2 here);
* the env step inside training: TD3 (its defaults, learning rate 1e-3 as ``conf/agent/td3.yaml``,
  a buffer of 20 000 transitions) on :mod:`jaxrl_delay.envs.yielding` in float32, 20 runs vmapped
  (delays 0 .. 0.19 s, El Centro x1.5, 2000-step episodes) in ``trainer.make_batched``, one compiled
  call per episode: episode 0 collects (random actions, no updates), episode 1 learns (one update
  of batch 256 per env step). Beside it the env's ``step`` alone, 2000 steps in a jitted
  ``lax.scan`` vmapped over the same 20 runs, uniform random actions;
* OpenSees: the ten cases one after another, once each, timed per case (model build included) and
  in total, the results file rewritten after each case; about 32 min of the run's 40.

It prints the ratio OpenSees total / JAX ten-case total (vmapped and one by one, float64 and
float32), the env steps per second (in training, and the step alone) beside OpenSees's control
steps per second (a 0.01 s control step is two Newmark steps), the agreement of the peaks per case
(JAX float64 one by one against OpenSees), the Newton iterations per step of each case and, per
duration group, the mean over the steps of the largest count among the group's cases (what a
vmapped ``while_loop`` runs), and the fraction of the arithmetic limit each path reaches.
Results: ``benchmarks/results/bench_nonlinear_frame_ten_cases.json``.

**``--profile-vmap``: why the vmapped call is slower per record**, over the default mode's window
(20 s), float64 and float32: one record (El Centro x1.5), ten copies of that record in one vmapped
call (the same Newton iterations in every lane) and 1, 2 and 4 copies (the batched call's cost against
its lanes), the ten different records vmapped and one by one, with the iteration counts as above,
and the matvec limit. About 2 min; results
``benchmarks/results/bench_nonlinear_frame_profile_vmap.json``.

The arithmetic limit (every mode) is the time of the step's dense 291 x 291 matvecs alone (2k + 1 a
step at k iterations), measured in the same process.

Usage: ``python benchmarks/bench_nonlinear_frame.py [--seconds 20 | --full] [--rounds 3] [--quick]
[--opensees | --no-opensees] [--benchmark-files DIR] [--out PATH]`` (defaults: about 2 min on two
shared cores). ``--quick`` (CI smoke): a 2 s window, one round, no OpenSees unless ``--opensees`` is
given, and writes ``bench_nonlinear_frame_quick.json``. ``--ten-cases [--rounds 2] [--no-opensees]``
(about 40 min); for development only, ``--cases 0,2`` (indices into ``BENCHMARK_CASES``) and
``--seconds S`` cut it to those cases and to the first S seconds of each (and S / 0.01 s training
episodes). ``--profile-vmap [--seconds 20] [--rounds 2]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import statistics
import sys
import time
from pathlib import Path

_HERE = Path(__file__).resolve().parent
if str(_HERE) not in sys.path:
    sys.path.insert(0, str(_HERE))

import harness  # noqa: E402  (imports neither jax nor the package: XLA flags can still be set)
from _provenance import REPO, machine, provenance  # noqa: E402

DEFAULT_FILES = _HERE.parents[1] / "shared" / "data" / "ohtori"
OPENSEES_FRAME = REPO / "tests" / "opensees_frame.py"
SINGLE_CASE = 2  # BENCHMARK_CASES[2]: El Centro x1.5, the first case that yields
FULL_SECONDS = 100.0
QUICK_SECONDS = 2.0
SYNTHETIC_DT, SYNTHETIC_PGA = 0.02, 1.5 * 3.417  # [s], [m/s^2]: El Centro's step and PGA x1.5
TEN_CASES_ROUNDS = 2
PROFILE_BATCHES = (1, 2, 4)  # --profile-vmap: vmapped copies of one record, besides ten
TRAIN_RUNS = 20  # vmapped runs of the training in --ten-cases
TRAIN_EPISODE_STEPS = 2000  # 20 s of 0.01 s control steps
TRAIN_BUFFER = 20_000  # transitions
RESULTS = _HERE / "results"


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--benchmark-files", type=Path, default=DEFAULT_FILES,
                    help="the user's copy of the benchmark's files (the four records)")
    ap.add_argument("--seconds", type=float, default=None,
                    help="the window [s] (default 20; --quick: 2; --ten-cases: each case's t_f, and a value "
                         "here cuts every case to it, for development)")
    ap.add_argument("--full", action="store_true", help=f"a {FULL_SECONDS:g} s window")
    ap.add_argument("--quick", action="store_true", help="CI smoke: a 2 s window, one round, no OpenSees")
    ap.add_argument("--ten-cases", action="store_true",
                    help="the ten cases over their own t_f, JAX (vmapped per duration, one by one, and the env "
                         "step in training) and OpenSees one after another (about 40 min)")
    ap.add_argument("--cases", default=None,
                    help="--ten-cases, for development only: comma-separated indices into BENCHMARK_CASES")
    ap.add_argument("--profile-vmap", action="store_true",
                    help="one record, ten copies of it vmapped, the ten records vmapped and one by one, with "
                         "their Newton iteration counts (about 2 min)")
    ap.add_argument("--rounds", type=int, default=None,
                    help=f"timed rounds of each JAX call, best taken (default 3; --quick: 1; --ten-cases and "
                         f"--profile-vmap: {TEN_CASES_ROUNDS})")
    group = ap.add_mutually_exclusive_group()
    group.add_argument("--opensees", dest="opensees", action="store_true", default=None,
                       help="run OpenSees (the default, except with --quick and --profile-vmap)")
    group.add_argument("--no-opensees", dest="opensees", action="store_false")
    ap.add_argument("--out", default=None, help="the results file (default benchmarks/results/"
                    "bench_nonlinear_frame.json; _quick.json, _ten_cases.json, _profile_vmap.json)")
    args = ap.parse_args(argv)
    if args.full and args.seconds is not None:
        ap.error("--full and --seconds exclude each other")
    if args.ten_cases and args.profile_vmap:
        ap.error("--ten-cases and --profile-vmap exclude each other")
    special = args.ten_cases or args.profile_vmap
    if special and (args.quick or args.full):
        ap.error("--quick and --full are for the default mode")
    if args.cases is not None and not args.ten_cases:
        ap.error("--cases is for --ten-cases")
    if args.cases is not None:
        try:
            args.cases = sorted({int(c) for c in args.cases.split(",") if c.strip()})
        except ValueError:
            ap.error(f"--cases: comma-separated whole numbers, got {args.cases!r}")
        if not args.cases or not all(0 <= c < 10 for c in args.cases):
            ap.error("--cases: indices 0 .. 9 into BENCHMARK_CASES")
    if not args.ten_cases:
        args.seconds = FULL_SECONDS if args.full else args.seconds or (QUICK_SECONDS if args.quick else 20.0)
    if args.seconds is not None and not args.seconds > 0:
        ap.error(f"--seconds must be positive, got {args.seconds}")
    args.rounds = args.rounds if args.rounds is not None else (
        1 if args.quick else TEN_CASES_ROUNDS if special else 3)
    if args.rounds < 1:
        ap.error("--rounds must be at least 1")
    if args.opensees is None:
        args.opensees = not (args.quick or args.profile_vmap)
    if args.out is None:
        suffix = ("_ten_cases" if args.ten_cases else "_profile_vmap" if args.profile_vmap else
                  "_quick" if args.quick else "")
        args.out = str(RESULTS / f"bench_nonlinear_frame{suffix}.json")
    return args


if __name__ == "__main__":
    ARGS = parse_args()
    harness.configure_xla(1)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxrl_delay.physics import nonlinear_frame as nf  # noqa: E402
from jaxrl_delay.physics.benchmark_model import (BENCHMARK_CASES, TWENTY_STORY_HEIGHTS,  # noqa: E402
                                                 read_benchmark_record)

PEAK_KEYS = ("drift_ratio", "absolute_acceleration", "base_shear")
MODES = {"single": "one record", "vmapped": "ten records, one vmapped call", "loop": "ten records, one by one"}


def load_opensees_frame():
    """(tests/opensees_frame.py as a module, None) or (None, why it cannot run)."""
    spec = importlib.util.spec_from_file_location("opensees_frame", OPENSEES_FRAME)
    if spec is None or not OPENSEES_FRAME.is_file():
        return None, f"{OPENSEES_FRAME} not found"
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    try:
        spec.loader.exec_module(module)
    except ImportError as err:
        del sys.modules[spec.name]
        return None, f"{OPENSEES_FRAME.name} does not import ({err})"
    reason = module.opensees_unavailable_reason()
    return (None, reason) if reason else (module, None)


def _synthetic(seed: int, seconds: float) -> tuple[np.ndarray, float]:
    n = int(np.floor(seconds / SYNTHETIC_DT + 1e-9)) + 1
    rng = np.random.default_rng(seed)
    t = np.arange(n) * SYNTHETIC_DT
    noise = np.convolve(rng.standard_normal(n), np.exp(-np.arange(20) / 4.0), mode="same")
    acc = noise * np.exp(-((t - 0.25 * t[-1]) / (0.3 * t[-1])) ** 2)
    return acc * SYNTHETIC_PGA / np.abs(acc).max(), SYNTHETIC_DT


def _have_files(folder: Path) -> bool:
    return folder.is_dir() and all((folder / f).is_file() for f in {c.file for c in BENCHMARK_CASES})


def records(folder: Path, seconds: float) -> tuple[list[tuple[np.ndarray, float]], list[str], str]:
    """The ten records (acceleration [m/s^2] at its own step, the step [s]), their labels, and the source."""
    files = sorted({c.file for c in BENCHMARK_CASES})
    if _have_files(folder):
        read = {f: read_benchmark_record(folder / f) for f in files}
        out = [(c.intensity * np.asarray(read[c.file].acceleration, np.float64), float(read[c.file].dt))
               for c in BENCHMARK_CASES]
        labels = [c.label for c in BENCHMARK_CASES]
        return out, labels, f"the benchmark's records in {folder}; the single record {labels[SINGLE_CASE]}"
    out = [_synthetic(i, seconds) for i in range(len(BENCHMARK_CASES))]
    labels = [f"synthetic {i}" for i in range(len(BENCHMARK_CASES))]
    return out, labels, (f"NO benchmark files in {folder}: SYNTHETIC motions ({seconds:g} s of filtered noise, "
                         f"PGA {SYNTHETIC_PGA:.3f} m/s^2, El Centro x1.5's)")


def _jax_peaks(frame, n_out: int, per_step: bool = False):
    """ground (S + 1,) -> (peak drift ratio, peak abs. acceleration, peak base shear of both frames [N],
    plastic connections, the mean over the outputs of the larger iteration count of their two Newmark
    steps) over the outputs 0.01 s .. the window's end; ``per_step`` adds those counts (n_out,)."""
    heights = jnp.asarray(np.asarray(TWENTY_STORY_HEIGHTS), frame.mass.dtype)

    def peaks(ground):
        r = nf.simulate(frame, ground, steps_per_output=2)
        window = slice(1, n_out + 1)
        out = (jnp.max(jnp.abs(r.drift[window] / heights)), jnp.max(jnp.abs(r.acceleration[window])),
               2.0 * jnp.max(jnp.abs(r.base_shear[window])), jnp.count_nonzero(r.peak_ductility > 1.0),
               jnp.mean(r.iterations[window].astype(frame.mass.dtype)))
        return out + (r.iterations[window],) if per_step else out

    return peaks


def _as_dict(values) -> dict:
    drift, acc, shear, count, iters = (np.atleast_1d(np.asarray(v, np.float64)) for v in values[:5])
    return {"drift_ratio": drift.tolist(), "absolute_acceleration": acc.tolist(), "base_shear": shear.tolist(),
            "plastic_connections": count.astype(int).tolist(), "mean_iterations": iters.tolist()}


def time_jax(grounds: np.ndarray, n_out: int, dtype, rounds: int, mode: str, per_step: bool = False):
    """mode: "single" (the single record), "vmapped" (all rows of ``grounds`` in one call) or "loop"
    (the rows one after another through the single record's executable, one call each).

    Returns the timing (a JSON-ready dict; "loop" adds each call's time in the best round) and, with
    ``per_step``, the (records, n_out) iteration counts per output (else None)."""
    frame = nf.benchmark_frame(dtype=dtype)
    peaks = _jax_peaks(frame, n_out, per_step)
    fn = jax.jit(jax.vmap(peaks) if mode == "vmapped" else peaks)
    args = [jnp.asarray(grounds, dtype)] if mode == "vmapped" else [jnp.asarray(g, dtype) for g in grounds]
    if mode == "single":
        args = [args[SINGLE_CASE]]
    t0 = time.perf_counter()
    compiled = fn.lower(args[0]).compile()
    compile_s = time.perf_counter() - t0

    def call():
        results, walls = [], []
        for a in args:
            t = time.perf_counter()
            results.append(jax.block_until_ready(compiled(a)))
            walls.append(time.perf_counter() - t)
        out = results[0] if mode != "loop" else [jnp.stack(r) for r in zip(*results)]
        return out, walls

    call()  # warm
    walls, per_call = [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        out, calls = call()
        walls.append(time.perf_counter() - t0)
        per_call.append(calls)
    n_records = 1 if mode == "single" else grounds.shape[0]
    best = int(np.argmin(walls))
    result = {"records": n_records, "compile_s": compile_s, "wall_s": walls, "best_s": walls[best],
              "median_s": statistics.median(walls), "per_record_s": walls[best] / n_records, "peaks": _as_dict(out)}
    if mode == "loop":
        result["per_call_s"] = per_call[best]
    iterations = np.atleast_2d(np.asarray(out[5])) if per_step else None
    return result, iterations


def _walls(call, rounds: int) -> list[float]:
    """Wall times [s] of ``rounds`` calls of ``call`` (its result waited for), after the caller's warm-up."""

    walls = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        jax.block_until_ready(call())
        walls.append(time.perf_counter() - t0)
    return walls


def matvec_seconds(n: int, dtype, rounds: int, count: int = 2000) -> float:
    """Best time [s] of one dense (n, n) matvec in a chain of ``count`` (an orthogonal matrix, so the
    vector neither grows nor decays): the operation that bounds a step of the JAX frame."""
    q, _ = np.linalg.qr(np.random.default_rng(0).standard_normal((n, n)))
    a, y0 = jnp.asarray(q, dtype), jnp.ones(n, dtype)
    chain = jax.jit(lambda a, y: jax.lax.fori_loop(0, count, lambda _, y: a @ y, y)).lower(a, y0).compile()
    jax.block_until_ready(chain(a, y0))
    return min(_walls(lambda: chain(a, y0), rounds)) / count


def _matvecs(rounds: int) -> tuple[int, dict]:
    n_dofs = int(nf.benchmark_frame(dtype=jnp.float32).mass.shape[0])
    with jax.enable_x64(True):
        matvec = {"float64": matvec_seconds(n_dofs, jnp.float64, rounds)}
    matvec["float32"] = matvec_seconds(n_dofs, jnp.float32, rounds)
    return n_dofs, matvec


def _limit(matvec_s: float, k: float) -> float:
    """Newmark steps/s that the dense matvecs alone allow at k iterations a step (2 k + 1 of them:
    per iteration k_eff_inv @ r and C @ v for the residual, and C @ v once more after it)."""
    return 1.0 / ((2.0 * k + 1.0) * matvec_s)


def iteration_stats(iterations: np.ndarray) -> dict:
    """(records, n_out) counts (the larger of each output's two Newmark steps) -> their mean per
    record, the mean over records, and the mean over outputs of the largest count among the records
    (what a vmapped while_loop iterates); ``work_ratio`` = (max + 1) / (mean + 1), the residual
    evaluations of the batched loop over those the records need (k + 1 a step)."""
    it = np.asarray(iterations, np.float64)
    per_record = it.mean(axis=1)
    batch_max = float(it.max(axis=0).mean())
    mean = float(per_record.mean())
    return {"mean_per_record": per_record.tolist(), "mean": mean, "batch_max_mean": batch_max,
            "work_ratio": (batch_max + 1.0) / (mean + 1.0)}


def time_opensees(osf, acc: np.ndarray, dt: float, seconds: float) -> dict:
    t0 = time.perf_counter()
    run = osf.run_uncontrolled(acc, dt, seconds)
    wall = time.perf_counter() - t0
    peaks = run.peaks(every=int(round(nf.OUTPUT_DT / osf.DT)))
    return {"records": 1, "wall_s": [wall], "best_s": wall, "median_s": wall, "per_record_s": wall,
            "analysis_s": run.wall_s, "peaks": {k: [v] for k, v in peaks.items()}}


def _rel(a: float, b: float) -> float:
    return (a - b) / b if b else float("nan")


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _write(path, out: dict) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(out, indent=2))


def main(args) -> dict:
    load_start = os.getloadavg()
    recs, labels, source = records(args.benchmark_files, args.seconds)
    n_out = int(round(args.seconds / nf.OUTPUT_DT))
    grounds = np.stack([nf.resample(acc, dt, duration=args.seconds) for acc, dt in recs])
    seconds = n_out * nf.OUTPUT_DT
    print(f"yielding 20-story frame, a {seconds:g} s window ({grounds.shape[1] - 1:,} Newmark steps of "
          f"{nf.DT} s per record): {source}", flush=True)
    print(f"load average at the start (1, 5, 15 min): {load_start[0]:.2f} {load_start[1]:.2f} {load_start[2]:.2f} "
          f"on {os.cpu_count()} cores", flush=True)

    osf, why = load_opensees_frame() if args.opensees else (None, "not asked (--quick or --no-opensees)")
    cases = {}
    for name, dtype in (("float64", jnp.float64), ("float32", jnp.float32)):
        with jax.enable_x64(dtype == jnp.float64):
            for mode, what in MODES.items():
                key = f"jax {name}, {what}"
                cases[key], _ = time_jax(grounds, n_out, dtype, args.rounds, mode)
                print(f"  {key}: compile {cases[key]['compile_s']:.1f} s, best {cases[key]['best_s']:.3f} s",
                      flush=True)
    if osf is not None:
        acc, dt = recs[SINGLE_CASE]
        cases["opensees, one record"] = time_opensees(osf, acc, dt, seconds)
        print(f"  opensees, one record: {cases['opensees, one record']['best_s']:.1f} s", flush=True)
    else:
        print(f"OpenSees NOT run: {why}. JAX only.", flush=True)
    n_dofs, matvec = _matvecs(args.rounds)
    load_end = os.getloadavg()

    reference = cases.get("opensees, one record")
    print(f"\n{'path':>44s} {'compile s':>9s} {'best s':>9s} {'median s':>9s} {'s/record':>9s} {'steps/s':>10s} "
          f"{'OpenSees/':>9s}")
    print(f"{'':>44s} {'':>9s} {'':>9s} {'':>9s} {'':>9s} {'':>10s} {'JAX':>9s}")
    steps = grounds.shape[1] - 1
    for name, c in cases.items():
        c["newmark_steps_per_s"] = steps * c["records"] / c["best_s"]
        if reference is not None:
            c["opensees_over_this_per_record"] = reference["per_record_s"] / c["per_record_s"]
        comp = f"{c['compile_s']:9.2f}" if "compile_s" in c else f"{'-':>9s}"
        ratio = f"{c['opensees_over_this_per_record']:9.1f}" if c is not reference and reference else f"{'-':>9s}"
        print(f"{name:>44s} {comp} {c['best_s']:9.3f} {c['median_s']:9.3f} {c['per_record_s']:9.4f} "
              f"{c['newmark_steps_per_s']:10,.0f} {ratio}")
    if reference is not None:
        print(f"(OpenSees: {reference['analysis_s']:.1f} s of it in the Newmark loop, the rest building the model)")

    print(f"\npeaks of {labels[SINGLE_CASE]} over {seconds:g} s (drift ratio, abs. acceleration [m/s^2], "
          "base shear of both frames [MN], plastic connections):")
    agreement = {}
    rows = [(k, c) for k, c in cases.items() if "one record" in k or "vmapped" in k]
    for name, c in rows:
        p = c["peaks"]
        i = SINGLE_CASE if c["records"] > 1 else 0
        line = (f"{name:>44s} {p['drift_ratio'][i]:.5f} {p['absolute_acceleration'][i]:.4f} "
                f"{p['base_shear'][i] / 1e6:.4f} {p['plastic_connections'][i]:4d}")
        if reference is not None and not name.startswith("opensees"):
            r = reference["peaks"]
            agreement[name] = {k: _rel(p[k][i], r[k][0]) for k in PEAK_KEYS}
            agreement[name]["plastic_connections"] = [p["plastic_connections"][i], r["plastic_connections"][0]]
            line += "   vs OpenSees: " + " ".join(f"{agreement[name][k]:+.2e}" for k in PEAK_KEYS)
        if "mean_iterations" in p:
            line += f"   iterations/step {p['mean_iterations'][i]:.2f}"
        print(line)
    print(f"\narithmetic limit (the dense {n_dofs} x {n_dofs} matvecs alone; a step of k iterations needs 2 k + 1):")
    limits = {}
    for name in ("float64", "float32"):
        c = cases[f"jax {name}, one record"]
        k = c["peaks"]["mean_iterations"][0]
        limit = _limit(matvec[name], k)
        limits[name] = {"matvec_s": matvec[name], "iterations_per_step": k, "limit_steps_per_s": limit,
                        "achieved_steps_per_s": c["newmark_steps_per_s"],
                        "achieved_over_limit": c["newmark_steps_per_s"] / limit}
        print(f"  {name}: a matvec {matvec[name] * 1e6:.1f} us ({2 * n_dofs**2 / matvec[name] / 1e9:.1f} GFlop/s), "
              f"k = {k:.2f} (the larger of each output's two steps): limit {limit:,.0f} steps/s; one record runs "
              f"{c['newmark_steps_per_s']:,.0f} steps/s, {100 * limits[name]['achieved_over_limit']:.0f} % of it")
    print(f"(jax {jax.__version__}, {jax.devices()[0].platform}; load average at the end: "
          f"{load_end[0]:.2f} {load_end[1]:.2f} {load_end[2]:.2f})")

    out = {"provenance": provenance(), "machine": {**machine(), "loadavg_start": list(load_start),
                                                   "loadavg_end": list(load_end)},
           "settings": {"seconds": seconds, "rounds": args.rounds, "source": source, "labels": labels,
                        "single_record": labels[SINGLE_CASE], "newmark_steps_per_record": steps,
                        "opensees": osf is not None, "opensees_not_run_because": why if osf is None else None},
           "cases": cases, "agreement_with_opensees": agreement, "arithmetic_limit": limits}
    _write(args.out, out)
    return out


# --------------------------------------------------------------------------------------------
# --profile-vmap: one record, ten copies of it vmapped, the ten records vmapped and one by one
# --------------------------------------------------------------------------------------------


def main_profile(args) -> dict:
    load_start = _load()
    recs, labels, source = records(args.benchmark_files, args.seconds)
    n_out = int(round(args.seconds / nf.OUTPUT_DT))
    grounds = np.stack([nf.resample(acc, dt, duration=args.seconds) for acc, dt in recs])
    copies = np.repeat(grounds[SINGLE_CASE:SINGLE_CASE + 1], grounds.shape[0], axis=0)
    seconds = n_out * nf.OUTPUT_DT
    print(f"profile of the vmapped call, a {seconds:g} s window: {source}; load average {load_start}", flush=True)
    results = {}
    for name, dtype in (("float64", jnp.float64), ("float32", jnp.float32)):
        with jax.enable_x64(dtype == jnp.float64):
            single, it_single = time_jax(grounds, n_out, dtype, args.rounds, "single", per_step=True)
            same, _ = time_jax(copies, n_out, dtype, args.rounds, "vmapped", per_step=True)
            vmapped, it_vmapped = time_jax(grounds, n_out, dtype, args.rounds, "vmapped", per_step=True)
            loop, it_loop = time_jax(grounds, n_out, dtype, args.rounds, "loop", per_step=True)
            sweep = {b: time_jax(copies[:b], n_out, dtype, args.rounds, "vmapped")[0] for b in PROFILE_BATCHES}
        sweep[copies.shape[0]] = same
        # The batched call's time against the lanes, in units of one record alone: T(b) = fixed + per_lane b.
        lanes = np.array(sorted(sweep), np.float64)
        units = np.array([sweep[int(b)]["best_s"] / single["best_s"] for b in lanes])
        per_lane, fixed = np.polyfit(lanes, units, 1)
        stats = iteration_stats(it_loop)
        k_single = float(it_single.mean())
        r = {"one record": single, "ten copies of it, one vmapped call": same,
             "ten records, one vmapped call": vmapped, "ten records, one by one": loop, "iterations": stats,
             "iterations_single": k_single,
             "vmapped_iterations_equal_one_by_one": bool(np.array_equal(it_vmapped, it_loop)),
             "copies_over_single_per_record": same["per_record_s"] / single["per_record_s"],
             "vmapped_over_copies": vmapped["best_s"] / same["best_s"],
             "vmapped_over_one_by_one": vmapped["best_s"] / loop["best_s"],
             "predicted_vmapped_over_copies": (stats["batch_max_mean"] + 1.0) / (k_single + 1.0),
             "copies_by_lanes": {int(b): {"best_s": sweep[int(b)]["best_s"], "over_one_record": u}
                                 for b, u in zip(lanes, units)},
             "copies_fit_over_one_record": {"fixed": float(fixed), "per_lane": float(per_lane)}}
        results[name] = r
        print(f"\n{name}: one record {single['best_s']:.3f} s (k = {k_single:.2f}); ten copies vmapped "
              f"{same['best_s']:.3f} s = {r['copies_over_single_per_record']:.2f} x one record per record; "
              f"ten records vmapped {vmapped['best_s']:.3f} s, one by one {loop['best_s']:.3f} s "
              f"(vmapped / one by one {r['vmapped_over_one_by_one']:.2f}, vmapped / copies "
              f"{r['vmapped_over_copies']:.2f})", flush=True)
        print(f"  iterations per output: mean over the ten {stats['mean']:.2f}, per record "
              + " ".join(f"{k:.2f}" for k in stats["mean_per_record"])
              + f"; the largest of the ten, averaged over the outputs, {stats['batch_max_mean']:.2f}; "
              f"(max + 1) / (k_single + 1) = {r['predicted_vmapped_over_copies']:.2f}; vmapped counts equal the "
              f"one-by-one counts: {r['vmapped_iterations_equal_one_by_one']}", flush=True)
        print("  copies of the record vmapped, the call over one record alone: "
              + ", ".join(f"{int(b)} lanes {u:.2f}" for b, u in zip(lanes, units))
              + f"; a straight line: {fixed:.2f} + {per_lane:.2f} per lane", flush=True)
    n_dofs, matvec = _matvecs(args.rounds)
    for name in matvec:
        single = results[name]["one record"]
        k = results[name]["iterations_single"]
        steps_per_s = 2 * n_out / single["best_s"]
        results[name]["arithmetic_limit"] = {"matvec_s": matvec[name], "limit_steps_per_s": _limit(matvec[name], k),
                                             "one_record_steps_per_s": steps_per_s,
                                             "one_record_over_limit": steps_per_s / _limit(matvec[name], k)}
        print(f"{name}: a {n_dofs} x {n_dofs} matvec {matvec[name] * 1e6:.1f} us; one record runs "
              f"{100 * results[name]['arithmetic_limit']['one_record_over_limit']:.0f} % of the matvec limit")
    out = {"provenance": provenance(), "machine": {**machine(), "loadavg_start": load_start, "loadavg_end": _load()},
           "settings": {"seconds": seconds, "rounds": args.rounds, "source": source, "labels": labels,
                        "single_record": labels[SINGLE_CASE]}, "results": results}
    print(f"load average at the end {out['machine']['loadavg_end']}")
    _write(args.out, out)
    return out


# --------------------------------------------------------------------------------------------
# --ten-cases: the ten cases over their own t_f
# --------------------------------------------------------------------------------------------


def ten_case_groups(folder: Path, indices: list[int], cap: float | None) -> list[dict]:
    """The cases grouped by duration as evaluate_ten_cases groups them: t_f, the case indices, and
    their grounds (case_ground's), each cut to ``cap`` seconds where given."""
    from jaxrl_delay.baselines.nonlinear_sample import case_ground

    by_duration: dict[float, list[int]] = {}
    for i in indices:
        t_f = float(BENCHMARK_CASES[i].t_f)
        t_f = t_f if cap is None else min(t_f, round(cap / nf.OUTPUT_DT) * nf.OUTPUT_DT)
        by_duration.setdefault(t_f, []).append(i)
    return [{"t_f": t_f, "cases": idx,
             "grounds": np.stack([case_ground(BENCHMARK_CASES[i]._replace(t_f=t_f), folder) for i in idx])}
            for t_f, idx in by_duration.items()]


def time_training(folder: Path, episode_steps: int, rounds: int) -> dict:
    """TD3 on the yielding env in float32, TRAIN_RUNS runs in make_batched: a collecting and a
    learning episode, one compiled call each; and the env's step alone in a vmapped scan."""
    from jaxrl_delay.envs import yielding
    from jaxrl_delay.learn import targets
    from jaxrl_delay.learn.td3 import TD3Config
    from jaxrl_delay.learn.trainer import RunParams, TrainSpec, make_batched
    from jaxrl_delay.physics.ground_motion import GroundMotion

    frame = nf.benchmark_frame(dtype=jnp.float32)
    config = yielding.YieldingEnvConfig(episode_steps=episode_steps)
    env = yielding.make_env(frame, config)
    case = BENCHMARK_CASES[SINGLE_CASE]
    record = read_benchmark_record(folder / case.file)
    motion = GroundMotion(dt=record.dt, acceleration=case.intensity * np.asarray(record.acceleration),
                          name=case.label)
    base = yielding.make_params(frame, motion, config, 0.0)
    delays = np.arange(TRAIN_RUNS) % (config.d_max_steps + 1)
    env_params = yielding.stack_params([base.replace(delay=jnp.asarray(d, jnp.int32)) for d in delays])
    runs = RunParams(env=env_params, target=targets.stack([targets.one_step(0.99, 1)] * TRAIN_RUNS),
                     seed=jnp.arange(TRAIN_RUNS, dtype=jnp.uint32))
    agent = TD3Config(learning_rate=1e-3, buffer_transitions=TRAIN_BUFFER)
    spec = TrainSpec(env=env, agent=agent, n_episodes=2)
    init, chunk = make_batched(spec)
    t0 = time.perf_counter()
    states = jax.block_until_ready(init(runs))
    init_s = time.perf_counter() - t0
    trips = jnp.int32(1)
    t0 = time.perf_counter()
    compiled = chunk.jitted.lower(states, runs, 0, 1, trips).compile()
    compile_s = time.perf_counter() - t0
    episodes = []
    for episode in (0, 1):  # 0 collects (random actions, no updates), 1 learns
        c0, t0 = time.process_time(), time.perf_counter()
        states, metrics = jax.block_until_ready(compiled(states, runs, episode, trips))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        loss = np.asarray(metrics["loss"])
        episodes.append({"episode": episode, "learns": episode >= agent.learning_starts_episodes, "wall_s": wall,
                         "cpu_s": cpu, "env_steps_per_s": TRAIN_RUNS * episode_steps / wall,
                         "loss_finite": bool(np.all(np.isfinite(loss))) if episode else None,
                         "peak_drift_ratio": np.asarray(metrics["peak_drift_ratio"]).ravel().tolist()})
    total = sum(e["wall_s"] for e in episodes)

    def rollout(params, key):
        _, state = env.reset(key, params)

        def body(state, k):
            action = jax.random.uniform(k, (env.action_dim,), jnp.float32, -1.0, 1.0)
            _, state, reward, _, _, _ = env.step(k, state, action, params)
            return state, reward

        state, rewards = jax.lax.scan(body, state, jax.random.split(key, episode_steps))
        return jnp.sum(rewards), jnp.max(state.frame.peak)

    keys = jax.random.split(jax.random.PRNGKey(0), TRAIN_RUNS)
    t0 = time.perf_counter()
    step_alone = jax.jit(jax.vmap(rollout)).lower(env_params, keys).compile()
    alone_compile_s = time.perf_counter() - t0
    jax.block_until_ready(step_alone(env_params, keys))
    walls = _walls(lambda: step_alone(env_params, keys), rounds)
    return {"settings": {"runs": TRAIN_RUNS, "episode_steps": episode_steps, "dtype": "float32",
                         "record": case.label, "delays_steps": delays.tolist(),
                         "agent": {"name": "td3", "hidden": list(agent.hidden), "batch_size": agent.batch_size,
                                   "train_every": agent.train_every, "updates_per_step": agent.updates_per_step,
                                   "learning_rate": agent.learning_rate,
                                   "buffer_transitions": agent.buffer_transitions},
                         "host_devices": len(jax.local_devices())},
            "init_s": init_s, "compile_s": compile_s, "episodes": episodes, "two_episodes_s": total,
            "env_steps_per_s_two_episodes": 2 * TRAIN_RUNS * episode_steps / total,
            "step_alone": {"compile_s": alone_compile_s, "wall_s": walls, "best_s": min(walls),
                           "env_steps_per_s": TRAIN_RUNS * episode_steps / min(walls)}}


def _agreement(jax_peaks: dict, j: int, os_peaks: dict) -> dict:
    out = {k: _rel(jax_peaks[k][j], os_peaks[k][0]) for k in PEAK_KEYS}
    out["plastic_connections"] = [jax_peaks["plastic_connections"][j], os_peaks["plastic_connections"][0]]
    return out


def summarise(groups: list[dict], jax_runs: dict, opensees: dict, matvec: dict | None,
              training: dict | None) -> dict:
    """Totals, ratios, per-case rows, the arithmetic limit and the env step against OpenSees's
    control steps from what has run so far."""
    labels = {i: BENCHMARK_CASES[i].label for g in groups for i in g["cases"]}
    steps = {i: g["grounds"].shape[1] - 1 for g in groups for i in g["cases"]}
    total_steps = sum(steps.values())
    totals = {}
    for name, modes in jax_runs.items():
        for mode, runs in modes.items():
            totals[f"jax {name}, {mode}"] = {"total_s": sum(r["best_s"] for r in runs),
                                             "compile_s": sum(r["compile_s"] for r in runs),
                                             "groups_best_s": [r["best_s"] for r in runs]}
    complete = bool(opensees) and all(labels[i] in opensees for i in labels)
    os_total = sum(opensees[labels[i]]["best_s"] for i in labels) if complete else None
    if complete:
        totals["opensees, one after another"] = {
            "total_s": os_total, "analysis_s": sum(opensees[labels[i]]["analysis_s"] for i in labels)}
        for key, t in totals.items():
            if key.startswith("jax"):
                t["opensees_over_this"] = os_total / t["total_s"]
    for t in totals.values():
        t["newmark_steps_per_s"] = total_steps / t["total_s"]
    rows = {}
    for g_index, g in enumerate(groups):
        for j, i in enumerate(g["cases"]):
            row = {"t_f": g["t_f"], "newmark_steps": steps[i]}
            for name, modes in jax_runs.items():
                if "one by one" in modes:
                    run = modes["one by one"][g_index]
                    row[f"jax {name}, one record s"] = run["per_call_s"][j]
                    row[f"jax {name} iterations"] = run["peaks"]["mean_iterations"][j]
            if labels[i] in opensees:
                o = opensees[labels[i]]
                row["opensees_s"] = o["best_s"]
                row["opensees_analysis_s"] = o["analysis_s"]
                row["opensees_peaks"] = {k: v[0] for k, v in o["peaks"].items()}
                for name, modes in jax_runs.items():
                    if "one by one" in modes:
                        row[f"agreement jax {name}"] = _agreement(modes["one by one"][g_index]["peaks"], j, o["peaks"])
                        row[f"opensees_over_jax_{name}_one_record"] = o["best_s"] / row[f"jax {name}, one record s"]
            rows[labels[i]] = row
    vmap_vs_loop = {}
    for name, modes in jax_runs.items():
        if "vmapped" in modes and "one by one" in modes:
            vmap_vs_loop[name] = max(abs(_rel(a, b)) for gv, gl in zip(modes["vmapped"], modes["one by one"])
                                     for k in PEAK_KEYS for a, b in zip(gv["peaks"][k], gl["peaks"][k]))
    limits = {}
    if matvec:
        for name, modes in jax_runs.items():
            loop = modes.get("one by one")
            if not loop:
                continue
            k = sum(r["peaks"]["mean_iterations"][j] * steps[i] for g, r in zip(groups, loop)
                    for j, i in enumerate(g["cases"])) / total_steps
            limit = _limit(matvec[name], k)
            limits[name] = {"matvec_s": matvec[name], "iterations_per_step": k, "limit_steps_per_s": limit}
            for mode in modes:
                achieved = totals[f"jax {name}, {mode}"]["newmark_steps_per_s"]
                limits[name][mode] = {"achieved_steps_per_s": achieved, "achieved_over_limit": achieved / limit}
    env_vs_opensees = None
    if training and complete:
        control = total_steps / 2 / os_total  # a 0.01 s control step is two Newmark steps
        env_vs_opensees = {
            "opensees_control_steps_per_s": control,
            "training_env_steps_per_s": training["env_steps_per_s_two_episodes"],
            "training_over_opensees": training["env_steps_per_s_two_episodes"] / control,
            "per_episode_over_opensees": [e["env_steps_per_s"] / control for e in training["episodes"]],
            "step_alone_env_steps_per_s": training["step_alone"]["env_steps_per_s"],
            "step_alone_over_opensees": training["step_alone"]["env_steps_per_s"] / control}
    return {"total_newmark_steps": total_steps, "opensees_complete": complete, "totals": totals, "cases": rows,
            "vmapped_vs_one_by_one_max_rel_peak_difference": vmap_vs_loop, "arithmetic_limit": limits,
            "env_step_vs_opensees_control_steps": env_vs_opensees}


def main_ten_cases(args) -> dict:
    folder = args.benchmark_files
    if not _have_files(folder):
        files = ", ".join(sorted({c.file for c in BENCHMARK_CASES}))
        raise SystemExit(f"--ten-cases needs the benchmark's record files ({files}) in {folder}; they are not "
                         "there. Give their folder with --benchmark-files DIR.")
    load_log = [["start", _load()]]
    indices = args.cases if args.cases is not None else list(range(len(BENCHMARK_CASES)))
    groups = ten_case_groups(folder, indices, args.seconds)
    episode_steps = TRAIN_EPISODE_STEPS if args.seconds is None else min(
        TRAIN_EPISODE_STEPS, int(round(args.seconds / nf.OUTPUT_DT)))
    osf, why = load_opensees_frame() if args.opensees else (None, "not asked (--no-opensees)")
    print(f"the ten cases: {len(indices)} case(s) in {len(groups)} duration group(s) "
          + ", ".join(f"{len(g['cases'])} x {g['t_f']:g} s" for g in groups)
          + f"; load average at the start {load_log[0][1]} on {os.cpu_count()} cores", flush=True)
    settings = {"cases": [BENCHMARK_CASES[i].label for i in indices], "case_indices": indices,
                "groups": [{"t_f": g["t_f"], "cases": [BENCHMARK_CASES[i].label for i in g["cases"]],
                            "newmark_steps": g["grounds"].shape[1] - 1} for g in groups],
                "cut_to_seconds": args.seconds, "rounds": args.rounds, "records": str(folder),
                "opensees": osf is not None, "opensees_not_run_because": why if osf is None else None}
    jax_runs: dict = {}
    iterations: dict = {}
    training = None
    opensees: dict = {}
    matvec = None

    def write(done: bool) -> dict:
        summary = summarise(groups, jax_runs, opensees, matvec, training)
        out = {"provenance": provenance(), "machine": {**machine(), "loadavg_start": load_log[0][1],
                                                       "loadavg_end": load_log[-1][1], "loadavg_log": load_log},
               "settings": settings, "complete": done, "summary": summary, "jax": jax_runs,
               "iterations_per_group": iterations, "training": training, "opensees": opensees}
        _write(args.out, out)
        return out

    for name, dtype in (("float64", jnp.float64), ("float32", jnp.float32)):
        jax_runs[name] = {"vmapped": [], "one by one": []}
        with jax.enable_x64(dtype == jnp.float64):
            for g in groups:
                n_out = (g["grounds"].shape[1] - 1) // 2
                for mode, key in (("vmapped", "vmapped"), ("loop", "one by one")):
                    run, its = time_jax(g["grounds"], n_out, dtype, args.rounds, mode, per_step=True)
                    run["t_f"], run["cases"] = g["t_f"], [BENCHMARK_CASES[i].label for i in g["cases"]]
                    jax_runs[name][key].append(run)
                    if mode == "loop":
                        iterations.setdefault(name, []).append({"t_f": g["t_f"], **iteration_stats(its)})
                    print(f"  jax {name}, {len(g['cases'])} x {g['t_f']:g} s, {key}: compile {run['compile_s']:.1f} s, "
                          f"best {run['best_s']:.2f} s", flush=True)
    load_log.append(["after the JAX ten cases", _load()])
    _, matvec = _matvecs(args.rounds)
    write(False)

    print(f"training: TD3 on the yielding env, float32, {TRAIN_RUNS} runs, {episode_steps}-step episodes", flush=True)
    training = time_training(folder, episode_steps, args.rounds)
    load_log.append(["after the training", _load()])
    for e in training["episodes"]:
        print(f"  episode {e['episode']} ({'learns' if e['learns'] else 'collects'}): {e['wall_s']:.1f} s, "
              f"{e['env_steps_per_s']:,.0f} env steps/s", flush=True)
    print(f"  the env step alone: {training['step_alone']['best_s']:.2f} s, "
          f"{training['step_alone']['env_steps_per_s']:,.0f} env steps/s", flush=True)
    write(False)

    if osf is not None:
        recs, _, _ = records(folder, 0.0)
        for g in groups:
            for i in g["cases"]:
                acc, dt = recs[i]
                label = BENCHMARK_CASES[i].label
                opensees[label] = time_opensees(osf, acc, dt, g["t_f"])
                load_log.append([f"after OpenSees {label}", _load()])
                print(f"  opensees {label}, {g['t_f']:g} s: {opensees[label]['best_s']:.1f} s "
                      f"(load {load_log[-1][1]})", flush=True)
                write(False)
    else:
        print(f"OpenSees NOT run: {why}. JAX only.", flush=True)
    load_log.append(["end", _load()])
    out = write(True)
    report_ten_cases(out)
    return out


def report_ten_cases(out: dict) -> None:
    s, training = out["summary"], out["training"]
    print(f"\n{'path':>40s} {'total s':>9s} {'compile s':>9s} {'steps/s':>10s} {'OpenSees/JAX':>12s}")
    for key, t in s["totals"].items():
        ratio = f"{t['opensees_over_this']:12.1f}" if "opensees_over_this" in t else f"{'-':>12s}"
        comp = f"{t['compile_s']:9.1f}" if "compile_s" in t else f"{'-':>9s}"
        print(f"{key:>40s} {t['total_s']:9.2f} {comp} {t['newmark_steps_per_s']:10,.0f} {ratio}")
    print(f"\n{'case':>16s} {'t_f':>5s} {'jax f64 s':>9s} {'jax f32 s':>9s} {'OpenSees s':>10s} {'OS/f64':>7s} "
          f"{'k f64':>6s}  agreement f64 (drift, acc, shear; plastic JAX/OS)")
    for label, row in s["cases"].items():
        os_s = row.get("opensees_s")
        line = (f"{label:>16s} {row['t_f']:5g} {row.get('jax float64, one record s', float('nan')):9.3f} "
                f"{row.get('jax float32, one record s', float('nan')):9.3f} "
                f"{os_s if os_s is not None else float('nan'):10.1f} "
                f"{row.get('opensees_over_jax_float64_one_record', float('nan')):7.0f} "
                f"{row.get('jax float64 iterations', float('nan')):6.2f}")
        a = row.get("agreement jax float64")
        if a:
            line += "  " + " ".join(f"{a[k]:+.1e}" for k in PEAK_KEYS) + \
                f"; {a['plastic_connections'][0]}/{a['plastic_connections'][1]}"
        print(line)
    for name, groups in out["iterations_per_group"].items():
        for g in groups:
            print(f"iterations {name}, {g['t_f']:g} s group: mean {g['mean']:.2f}, the group's largest per output "
                  f"{g['batch_max_mean']:.2f}, (max + 1) / (mean + 1) = {g['work_ratio']:.2f}")
    for name, lim in s["arithmetic_limit"].items():
        parts = ", ".join(f"{mode} {100 * v['achieved_over_limit']:.0f} %" for mode, v in lim.items()
                          if isinstance(v, dict))
        print(f"arithmetic limit {name}: matvec {lim['matvec_s'] * 1e6:.1f} us, k = {lim['iterations_per_step']:.2f}, "
              f"limit {lim['limit_steps_per_s']:,.0f} steps/s; reached: {parts}")
    if training:
        print(f"training: {training['env_steps_per_s_two_episodes']:,.0f} env steps/s over the two episodes ("
              + ", ".join(f"episode {e['episode']} {e['env_steps_per_s']:,.0f}" for e in training["episodes"])
              + f"); the env step alone {training['step_alone']['env_steps_per_s']:,.0f}")
        e = s["env_step_vs_opensees_control_steps"]
        if e:
            print(f"OpenSees: {e['opensees_control_steps_per_s']:,.1f} control steps/s (0.01 s, 2 Newmark steps each) "
                  f"over the cases; training / OpenSees {e['training_over_opensees']:,.0f} (per episode "
                  + ", ".join(f"{r:,.0f}" for r in e["per_episode_over_opensees"])
                  + f"), the env step alone / OpenSees {e['step_alone_over_opensees']:,.0f}")
    print(f"load average: {out['machine']['loadavg_log']}")


if __name__ == "__main__":
    (main_ten_cases if ARGS.ten_cases else main_profile if ARGS.profile_vmap else main)(ARGS)
    sys.exit(0)
