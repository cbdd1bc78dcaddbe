"""Provenance for the benchmarks' result files: which code, machine, packages and time wrote them.

Every benchmark script writes ``provenance()`` under ``"provenance"`` and ``machine()`` under
``"machine"`` (adding ``loadavg_end`` when it finishes). The record the runner writes into every run
folder (:func:`jaxrl_delay.run.provenance.versions`: versions, devices, CPU, git commit, date) is its
core; a timing adds the peers' versions, whether the tree had changes and the command line. Both
functions import jax: call them after the script has set its XLA flags.
"""

from __future__ import annotations

import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# Besides the runner's record: the peers' packages, as pip spells them (null where not installed).
PEER_PACKAGES = ("jaxlib", "gymnax", "gymnasium", "stable-baselines3", "torch", "rejax")


def _git(repo: Path, *args: str) -> str | None:
    """stdout of a read-only git command in ``repo``, or None where git or the repository is missing."""
    try:
        out = subprocess.run(["git", "--no-optional-locks", *args], cwd=repo, capture_output=True, text=True,
                             timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def git_commit(repo: Path | str = REPO) -> str | None:
    """``git rev-parse HEAD`` of ``repo`` (any checkout, e.g. a baseline's), or None."""
    return _git(Path(repo), "rev-parse", "HEAD") or None


def git_dirty(repo: Path | str = REPO) -> bool | None:
    """Whether tracked files differ from HEAD (the commit alone does not name the code), or None."""
    status = _git(Path(repo), "status", "--porcelain", "--untracked-files=no")
    return None if status is None else bool(status)


def package_versions(packages=PEER_PACKAGES) -> dict:
    out = {}
    for name in packages:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def provenance() -> dict:
    """The runner's versions record plus the peers' versions, the tree's state and the command."""
    from jaxrl_delay.run.provenance import versions

    return {
        **versions(),
        "git_dirty": git_dirty(),
        "repository": str(REPO),
        "packages": package_versions(),
        "command": [Path(sys.argv[0]).name, *sys.argv[1:]] if sys.argv and sys.argv[0] else None,
    }


def machine() -> dict:
    """What a timing saw of the machine: cores, XLA flags, the load at the start, the package it timed."""
    import jaxrl_delay

    return {
        "cpu_count": os.cpu_count(),
        "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "package": str(Path(jaxrl_delay.__file__).resolve().parent),
        "loadavg_start": list(os.getloadavg()),
    }
