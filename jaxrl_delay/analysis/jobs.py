"""Running ``python -m jaxrl_delay`` jobs from the study and the delay curve (each job checkpoints,
resumes, and is never recomputed once finished)."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the repository (analysis/ -> jaxrl_delay/ -> root)


def _records_dir() -> Path:
    return Path(os.environ.get("JAXRL_DELAY_RECORDS", ROOT.parent / "shared" / "data" / "records"))


def run_part(name: str, overrides: list[str], out: Path) -> float:
    cmd = [sys.executable, "-m", "jaxrl_delay", *overrides, f"name={name}", f"hydra.run.dir={out / name}"]
    print("$", " ".join(cmd), flush=True)
    t0 = time.time()
    subprocess.run(cmd, cwd=ROOT, check=True)
    return time.time() - t0


def add_bounds_to_part(name: str, overrides: list[str], out: Path) -> None:
    """``python -m jaxrl_delay.run.add_bounds`` on a finished part (a no-op where it has its bounds)."""
    cmd = [sys.executable, "-m", "jaxrl_delay.run.add_bounds", str(out / name), *overrides, f"name={name}"]
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=ROOT, check=True)


def job_parser(description: str, name: str, jobs: dict, seeds: int) -> argparse.ArgumentParser:
    """The command line shared by the job runners (the delay curve, the safe learner)."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", default=str(ROOT / "outputs" / name))
    ap.add_argument("--seeds", type=int, default=seeds)
    ap.add_argument("--episodes", type=int, default=400)
    ap.add_argument("--only", nargs="*", choices=sorted(jobs), help="run only these jobs")
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("overrides", nargs="*", help="more key=value overrides for every job")
    return ap


def run_jobs(ap: argparse.ArgumentParser, args, jobs: dict, module: str) -> tuple[Path, str]:
    """Run the jobs ``args`` asks for (finished ones are read, not rerun); returns the output folder
    and the command that regenerates it."""
    if args.seeds < 1 or args.episodes < 1:
        ap.error("--seeds and --episodes must be at least 1")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = "[" + ",".join(str(s) for s in range(args.seeds)) + "]"
    if not args.report_only:
        for name, overrides in jobs.items():
            if not args.only or name in args.only:
                run_part(name, [*overrides, f"grid.seeds={seeds}", f"train.episodes={args.episodes}",
                                *args.overrides], out)
    return out, f"python -m {module} --seeds {args.seeds} --episodes {args.episodes} --out {args.out}"
