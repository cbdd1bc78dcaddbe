"""Provenance for the benchmarks' result files: which code, machine, packages and time wrote them.

Every benchmark script puts ``provenance()`` into the JSON it writes, under the key
``"provenance"``. It imports nothing heavy (package versions come from the installed
distributions' metadata), so a script can call it before it sets XLA flags and imports jax.
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# Recorded when installed, null otherwise. Distribution names, as pip spells them.
PACKAGES = ("jaxrl_delay", "jax", "jaxlib", "numpy", "optax", "flax", "gymnax", "gymnasium",
            "stable-baselines3", "torch")


def _git(repo: Path, *args: str) -> str | None:
    """stdout of a read-only git command in ``repo``, or None where git or the repository is missing."""
    try:
        out = subprocess.run(["git", "--no-optional-locks", *args], cwd=repo, capture_output=True, text=True,
                             timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def git_commit(repo: Path | str = REPO) -> str | None:
    """``git rev-parse HEAD`` of ``repo``, or None."""
    return _git(Path(repo), "rev-parse", "HEAD") or None


def git_dirty(repo: Path | str = REPO) -> bool | None:
    """Whether tracked files differ from HEAD (the commit alone does not name the code), or None."""
    status = _git(Path(repo), "status", "--porcelain", "--untracked-files=no")
    return None if status is None else bool(status)


def cpu_model() -> str:
    """The first ``model name`` in /proc/cpuinfo, else ``platform.processor()``."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def package_versions(packages=PACKAGES) -> dict:
    out = {}
    for name in packages:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def provenance(packages=PACKAGES, repo: Path | str = REPO) -> dict:
    """Git commit (and whether the tree is modified), CPU, platform, package versions, UTC date."""
    return {
        "git_commit": git_commit(repo),
        "git_dirty": git_dirty(repo),
        "repository": str(Path(repo).resolve()),
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "packages": package_versions(packages),
        "date_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "command": [Path(sys.argv[0]).name, *sys.argv[1:]] if sys.argv and sys.argv[0] else None,
    }
