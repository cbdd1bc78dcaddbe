"""Experiment tracking: per-episode training metrics to TensorBoard and/or offline W&B.

Off by default; turned on in the config (``tracking.tensorboard=true``, ``tracking.wandb=true``).
The runner hands over each chunk's metrics as host numpy arrays of shape
``(n_runs, n_episodes_in_chunk)``, and :meth:`Tracker.log_chunk` writes one scalar per run, per
metric, per episode, at global step = episode index. NaN values (e.g. the loss before learning
starts) are skipped, not written.

What is written where (``out_dir`` is the run directory the runner writes into):

* TensorBoard, ``tracking.tensorboard=true``: one event-file directory per run,
  ``out_dir/tensorboard/<run_dir_name(label)>/events.out.tfevents.*``, with scalar tags
  ``train/<metric>`` (``train/mean_reward``, ``train/loss``, ...). View with
  ``tensorboard --logdir out_dir/tensorboard``; each run of the grid is one TensorBoard run.
* W&B, ``tracking.wandb=true``: ONE offline W&B run for the whole grid (never network; upload
  later with ``wandb sync out_dir/wandb/offline-run-*``), under ``out_dir/wandb/``, project
  ``tracking.wandb_project``, with keys ``<run label>/train/<metric>`` and W&B step = episode.
  One run with per-run-prefixed keys rather than one W&B run per grid run: it needs no
  concurrent-runs support from wandb (``reinit="create_new"`` is recent) and starts one run, not
  one per seed x delay x method.

The writer libraries are imported only when their flag is on, so a default install (and the
disabled tracker) imports neither. tensorboardX comes with the ``tracking`` extra
(``pip install "jaxrl_delay[tracking]"``); wandb is heavier and has its own extra
(``pip install "jaxrl_delay[wandb]"``). This module does not import jax.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

TAG_PREFIX = "train/"
EXTRA = "pip install 'jaxrl_delay[tracking]'"

# W&B refuses project names with these characters (and longer than 128 characters).
_WANDB_PROJECT_FORBIDDEN = set('/\\#?%:')


def _check(condition: bool, key: str, value, why: str) -> None:
    if not condition:
        raise ValueError(f"tracking.{key}: {why}, got {value!r}")


@dataclasses.dataclass(frozen=True)
class TrackingConfig:
    """Which trackers to write to; all off by default.

    Plain types and defaults only, so the Hydra ``tracking`` schema can be derived from it.
    """

    tensorboard: bool = False  # TensorBoard event files under out_dir/tensorboard/<run>/
    wandb: bool = False  # one offline W&B run under out_dir/wandb/ (mode="offline", never network)
    wandb_project: str = "jaxrl_delay"  # the W&B project the offline run is filed under

    def __post_init__(self):
        # bool is checked exactly: 0/1 or "false" would be truthy/falsy by accident.
        _check(isinstance(self.tensorboard, bool), "tensorboard", self.tensorboard, "must be true or false")
        _check(isinstance(self.wandb, bool), "wandb", self.wandb, "must be true or false")
        _check(isinstance(self.wandb_project, str), "wandb_project", self.wandb_project, "must be a string")
        _check(self.wandb_project.strip() != "", "wandb_project", self.wandb_project, "must not be empty")
        _check(len(self.wandb_project) <= 128, "wandb_project", self.wandb_project, "must be at most 128 characters")
        bad = sorted(_WANDB_PROJECT_FORBIDDEN & set(self.wandb_project))
        _check(not bad, "wandb_project", self.wandb_project, f"must not contain {''.join(bad)!r} (W&B refuses them)")

    @property
    def enabled(self) -> bool:
        return self.tensorboard or self.wandb


class TrackingDependencyError(ImportError):
    """A tracker is switched on in the config but its library is not installed."""


def run_dir_name(label: str) -> str:
    """The filesystem-safe directory name of a run label: ``one_step|5s|seed0`` -> ``one_step_5s_seed0``.

    Every run of characters outside ``[A-Za-z0-9._=+-]`` becomes one ``_``; leading dots are
    dropped so a label can never name a hidden directory, ``.`` or ``..``.
    """
    name = re.sub(r"[^A-Za-z0-9._=+-]+", "_", label).lstrip(".")
    return name or "run"


# A per-process counter in the event-file names: tensorboardX names files by the second and the
# host only, so a tracker reopened within the same second (a quick resume, a test) would
# otherwise overwrite the earlier file. Zero-padded so the files also sort in creation order,
# the order TensorBoard reads them in.
_FILE_COUNTER = itertools.count()


class Tracker:
    """Writes training metrics chunk by chunk; see the module docstring for what goes where.

    Made by :func:`open_tracker`. Use as a context manager, or call :meth:`close` at the end
    (it flushes everything to disk; a closed tracker refuses further chunks).
    """

    def __init__(self, config: TrackingConfig, out_dir: Path, run_labels: list[str], *, resume_episode: int = 0):
        labels = [str(label) for label in run_labels]
        if not labels:
            raise ValueError("open_tracker: run_labels must name at least one run, got []")
        if len(set(labels)) != len(labels):
            raise ValueError(f"open_tracker: run_labels has duplicates, got {labels!r}")
        if isinstance(resume_episode, bool) or not isinstance(resume_episode, (int, np.integer)) or resume_episode < 0:
            raise ValueError(f"open_tracker: resume_episode must be a non-negative int, got {resume_episode!r}")
        self.config = config
        self.out_dir = Path(out_dir)
        self.run_labels = labels
        self._next_episode = int(resume_episode)
        self._closed = False
        self._tb_writers: list = []
        self._wandb_run = None
        if config.tensorboard:
            self._open_tensorboard(int(resume_episode))
        if config.wandb:
            try:
                self._open_wandb()
            except BaseException:
                self.close()  # don't leave the TensorBoard writer threads behind
                raise

    # ------------------------------------------------------------------ opening
    def _open_tensorboard(self, resume_episode: int) -> None:
        try:
            from tensorboardX import SummaryWriter
        except ModuleNotFoundError as err:
            if err.name != "tensorboardX":
                raise
            raise TrackingDependencyError(
                f"tracking.tensorboard=true needs the tensorboardX package, which is not installed: {EXTRA}"
            ) from None
        dirs = {}
        for label in self.run_labels:
            name = run_dir_name(label)
            if name in dirs:
                raise ValueError(
                    f"tracking.tensorboard: run labels {dirs[name]!r} and {label!r} both map to the directory "
                    f"{name!r}; make the labels differ in letters, digits or . _ = + -"
                )
            dirs[name] = label
        root = self.out_dir / "tensorboard"
        suffix = f".{os.getpid()}.{next(_FILE_COUNTER):06d}"
        for name in dirs:
            self._tb_writers.append(
                SummaryWriter(
                    logdir=str(root / name),
                    filename_suffix=suffix,
                    # On a resume, TensorBoard hides what an earlier process wrote from this
                    # episode on (it may have logged chunks the checkpoint does not contain).
                    purge_step=resume_episode if resume_episode > 0 else None,
                    # A chunk is thousands of scalars: a short queue would make each add block
                    # on the writer thread. Flushing every few seconds keeps a live TensorBoard
                    # current without a flush per scalar.
                    max_queue=10_000,
                    flush_secs=5,
                )
            )

    def _open_wandb(self) -> None:
        try:
            import wandb
        except ModuleNotFoundError as err:
            if err.name != "wandb":
                raise
            raise TrackingDependencyError(
                "tracking.wandb=true needs the wandb package, which is not installed: pip install \"jaxrl_delay[wandb]\""
            ) from None
        # wandb silently falls back to a temporary directory when `dir` does not exist.
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self._wandb_run = wandb.init(
            project=self.config.wandb_project,
            dir=str(self.out_dir),  # wandb writes into <dir>/wandb/
            name=self.out_dir.name or None,
            mode="offline",  # never network; `wandb sync` uploads later, if ever
            config={"run_labels": list(self.run_labels), "out_dir": str(self.out_dir)},
            # Leave the process's stdout/stderr alone: the runner owns its console output.
            settings=wandb.Settings(console="off"),
        )

    # ------------------------------------------------------------------ writing
    def log_chunk(self, first_episode: int, metrics: Mapping[str, np.ndarray]) -> None:
        """Write one chunk: ``metrics[name][run, i]`` is run ``run``'s ``name`` in episode ``first_episode + i``.

        Every array must have shape ``(n_runs, n_episodes_in_chunk)``, the same for all metrics,
        with runs in the order of ``run_labels``. NaN values are skipped. Chunks must come in
        episode order without overlap (TensorBoard and W&B both expect increasing steps).
        """
        if self._closed:
            raise RuntimeError("Tracker.log_chunk: the tracker is closed")
        arrays, n = self._check_chunk(first_episode, metrics)
        first = int(first_episode)
        if n == 0:
            return
        self._next_episode = first + n
        if not self.config.enabled:
            return
        steps = np.arange(first, first + n)
        wandb_rows: dict[int, dict[str, float]] = {}
        for name, values in arrays.items():
            tag = TAG_PREFIX + name
            for r, label in enumerate(self.run_labels):
                keep = ~np.isnan(values[r])
                for step, value in zip(steps[keep].tolist(), values[r][keep].tolist()):
                    if self._tb_writers:
                        self._tb_writers[r].add_scalar(tag, value, step)
                    if self._wandb_run is not None:
                        wandb_rows.setdefault(step, {})[f"{label}/{tag}"] = value
        # One W&B log call per episode, in step order: W&B drops rows whose step goes backwards.
        for step in sorted(wandb_rows):
            self._wandb_run.log(wandb_rows[step], step=step)

    def _check_chunk(self, first_episode, metrics) -> tuple[dict[str, np.ndarray], int]:
        # Checked also when tracking is off, so a wiring mistake shows in the (untracked) tests
        # and not first in someone's tracked experiment.
        if isinstance(first_episode, bool) or not isinstance(first_episode, (int, np.integer)) or first_episode < 0:
            raise ValueError(f"Tracker.log_chunk: first_episode must be a non-negative int, got {first_episode!r}")
        if first_episode < self._next_episode:
            raise ValueError(
                f"Tracker.log_chunk: chunks must come in episode order; episode {first_episode} is before "
                f"{self._next_episode}, the first episode not yet logged"
            )
        arrays: dict[str, np.ndarray] = {}
        n = None
        for name, v in metrics.items():
            a = np.asarray(v, dtype=np.float64)
            if a.ndim != 2 or a.shape[0] != len(self.run_labels):
                raise ValueError(
                    f"Tracker.log_chunk: metric {name!r} must have shape (n_runs={len(self.run_labels)}, "
                    f"n_episodes), got {a.shape}"
                )
            if n is None:
                n = a.shape[1]
            elif a.shape[1] != n:
                raise ValueError(
                    f"Tracker.log_chunk: metric {name!r} covers {a.shape[1]} episodes, the others {n}"
                )
            arrays[str(name)] = a
        return arrays, n or 0

    # ------------------------------------------------------------------ closing
    def close(self) -> None:
        """Flush and close every writer; calling it again does nothing.

        TensorBoard files are complete when this returns. wandb's background service finishes
        writing the offline ``.wandb`` file shortly after; it is complete at the latest when the
        process exits (or after ``wandb.teardown()``), before ``wandb sync`` is run on it.
        """
        if self._closed:
            return
        self._closed = True
        writers, self._tb_writers = self._tb_writers, []
        run, self._wandb_run = self._wandb_run, None
        try:
            for w in writers:
                w.close()  # drains the writer thread's queue, then closes the file
        finally:
            if run is not None:
                run.finish()

    def __enter__(self) -> Tracker:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()


def open_tracker(
    config: TrackingConfig, out_dir: Path, run_labels: list[str], *, resume_episode: int = 0
) -> Tracker:
    """Open the trackers ``config`` switches on, for the runs ``run_labels`` (in the metrics' run order).

    With every flag off the tracker writes nothing and imports nothing (it still checks the
    shapes handed to :meth:`Tracker.log_chunk`). Call it before the first chunk, so a missing
    library (:class:`TrackingDependencyError`, an ImportError) fails before anything is compiled.

    ``resume_episode``: the episode a resumed run restarts from (the checkpoint's episodes_done).
    TensorBoard then hides whatever an earlier process logged from that episode on; W&B starts a
    new offline run (offline runs cannot be resumed), whose steps start there.
    """
    if not isinstance(config, TrackingConfig):
        raise TypeError(f"open_tracker: config must be a TrackingConfig, got {type(config).__name__}")
    return Tracker(config, Path(out_dir), list(run_labels), resume_episode=resume_episode)
