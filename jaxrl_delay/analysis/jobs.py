"""Running ``python -m jaxrl_delay`` jobs from the study and the delay curve (each job checkpoints,
resumes, and is never recomputed once finished)."""

from __future__ import annotations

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
