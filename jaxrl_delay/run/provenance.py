"""Where a result came from: versions, devices, CPU model, git commit and date (``versions.json``).

The runner writes :func:`versions` into every run folder; the benchmarks write the same record
beside their timings.
"""

from __future__ import annotations

import datetime
import platform
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what :mod:`platform` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def git_commit() -> str | None:
    """The checkout's commit, or None for an installed copy (not a git checkout)."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True,
                             text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return (out.stdout.strip() or None) if out.returncode == 0 else None


def versions(devices=None) -> dict:
    """Python, platform, jax, flax, optax and numpy versions, the backend and ``devices`` (default:
    every local device), the CPU model, the git commit and the date (UTC, ISO 8601)."""
    import flax
    import optax

    devices = jax.local_devices() if devices is None else devices
    return {"python": sys.version.split()[0], "platform": platform.platform(), "jax": jax.__version__,
            "flax": flax.__version__, "optax": optax.__version__, "numpy": np.__version__,
            "backend": jax.default_backend(), "devices": [str(d) for d in devices], "cpu": cpu_model(),
            "git_commit": git_commit(), "date_utc": datetime.datetime.now(datetime.timezone.utc).isoformat()}
