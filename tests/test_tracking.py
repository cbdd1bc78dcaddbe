"""Experiment tracking: what the tracker writes is read back with TensorBoard's own reader.

tensorboardX (the writer) and tensorboard (the reader) are test dependencies: without them these
tests fail rather than skip. The W&B check reads the offline run's transaction log back; it runs
only where wandb is installed (it is not a test dependency) and skips otherwise.
"""

import glob
import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxrl_delay.run.tracking import (
    Tracker,
    TrackingConfig,
    TrackingDependencyError,
    open_tracker,
    run_dir_name,
)

LABELS = ["one_step|5s|seed0", "filtered|5s|seed0"]
DIRS = ["one_step_5s_seed0", "filtered_5s_seed0"]
NAN = np.nan

# Two chunks of three episodes for the two runs. Values are exact in float32 (TensorBoard stores
# float32), so the read-back can be compared with ==. Run 0's loss is NaN in episode 0, as
# before learning starts.
CHUNK_0 = {
    "mean_reward": np.array([[0.5, 1.0, 1.5], [2.0, 2.5, 3.0]]),
    "loss": np.array([[NAN, 0.25, 0.125], [4.0, 8.0, 16.0]]),
}
CHUNK_1 = {
    "mean_reward": np.array([[1.75, 2.25, 2.75], [3.5, 3.25, 3.125]]),
    "loss": np.array([[0.0625, 0.03125, 0.5], [32.0, 64.0, 128.0]]),
}


def expected(run: int, metric: str, chunks=((0, CHUNK_0), (3, CHUNK_1))) -> list[tuple[int, float]]:
    out = []
    for first, chunk in chunks:
        for i, v in enumerate(chunk[metric][run]):
            if not np.isnan(v):
                out.append((first + i, float(v)))
    return out


def read_scalars(run_dir: Path) -> dict[str, list[tuple[int, float]]]:
    from tensorboard.backend.event_processing import event_accumulator as ea

    acc = ea.EventAccumulator(str(run_dir), size_guidance={ea.SCALARS: 0})  # 0: keep every value
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def all_files(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


# ---------------------------------------------------------------------------------- TensorBoard
def test_tensorboard_writes_every_episode_per_run_and_skips_nan(tmp_path):
    out = tmp_path / "run"
    with open_tracker(TrackingConfig(tensorboard=True), out, LABELS) as tracker:
        tracker.log_chunk(0, CHUNK_0)
        tracker.log_chunk(3, CHUNK_1)

    assert sorted(p.name for p in (out / "tensorboard").iterdir()) == sorted(DIRS)
    assert all(f.startswith("tensorboard/") for f in all_files(out))  # nothing else written
    for run, name in enumerate(DIRS):
        scalars = read_scalars(out / "tensorboard" / name)
        assert sorted(scalars) == ["train/loss", "train/mean_reward"]
        for metric in ("mean_reward", "loss"):
            assert scalars[f"train/{metric}"] == expected(run, metric), (name, metric)

    # The NaN loss of run 0 in episode 0 was skipped, not written as NaN; run 1 has all 6 episodes.
    run0_loss = read_scalars(out / "tensorboard" / DIRS[0])["train/loss"]
    assert [s for s, _ in run0_loss] == [1, 2, 3, 4, 5]
    assert not any(np.isnan(v) for _, v in run0_loss)
    assert [s for s, _ in read_scalars(out / "tensorboard" / DIRS[1])["train/loss"]] == [0, 1, 2, 3, 4, 5]


def test_tensorboard_resume_hides_what_an_earlier_process_logged_past_the_checkpoint(tmp_path):
    out = tmp_path / "run"
    with open_tracker(TrackingConfig(tensorboard=True), out, LABELS) as tracker:
        tracker.log_chunk(0, CHUNK_0)
        tracker.log_chunk(3, CHUNK_1)  # logged, then the process died before checkpointing it
    rerun = {k: v[:, :2] + 100.0 for k, v in CHUNK_1.items()}  # the resumed run redoes episodes 3-4
    with open_tracker(TrackingConfig(tensorboard=True), out, LABELS, resume_episode=3) as tracker:
        tracker.log_chunk(3, rerun)

    for run, name in enumerate(DIRS):
        assert len(list((out / "tensorboard" / name).iterdir())) == 2  # the earlier file is kept
        scalars = read_scalars(out / "tensorboard" / name)
        for metric in ("mean_reward", "loss"):
            want = expected(run, metric, chunks=((0, CHUNK_0), (3, rerun)))
            assert scalars[f"train/{metric}"] == want, (name, metric)
            assert 5 not in [s for s, _ in scalars[f"train/{metric}"]]


def test_missing_tensorboardx_names_the_key_and_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "tensorboardX", None)  # makes `import tensorboardX` fail
    with pytest.raises(TrackingDependencyError) as err:
        open_tracker(TrackingConfig(tensorboard=True), tmp_path / "run", LABELS)
    msg = str(err.value)
    assert "tracking.tensorboard" in msg and "pip install 'jaxrl_delay[tracking]'" in msg
    assert "\n" not in msg
    assert isinstance(err.value, ImportError)
    assert not (tmp_path / "run").exists()


def test_labels_that_collide_on_disk_are_refused(tmp_path):
    with pytest.raises(ValueError, match="both map to the directory 'a_b'"):
        open_tracker(TrackingConfig(tensorboard=True), tmp_path, ["a|b", "a_b"])


@pytest.mark.parametrize(
    "label, name",
    [
        ("one_step|5s|seed0", "one_step_5s_seed0"),
        ("filtered|0.5s|seed12", "filtered_0.5s_seed12"),
        ("a / b\\c", "a_b_c"),
        ("..", "run"),
        ("../../etc", "_.._etc"),
        ("", "run"),
    ],
)
def test_run_dir_name_is_filesystem_safe(label, name):
    assert run_dir_name(label) == name
    assert "/" not in name and "\\" not in name and not name.startswith(".")


# ---------------------------------------------------------------------------------- disabled
def test_disabled_tracker_writes_no_files(tmp_path):
    out = tmp_path / "run"
    with open_tracker(TrackingConfig(), out, LABELS) as tracker:
        assert isinstance(tracker, Tracker)
        tracker.log_chunk(0, CHUNK_0)
        tracker.log_chunk(3, CHUNK_1)
    assert all_files(tmp_path) == []
    assert not out.exists()


def test_disabled_tracker_and_the_module_import_neither_jax_nor_a_writer(tmp_path):
    # In a fresh interpreter: this test process may already have imported them.
    code = (
        "import sys, numpy as np\n"
        "from pathlib import Path\n"
        "from jaxrl_delay.run.tracking import TrackingConfig, open_tracker\n"
        f"t = open_tracker(TrackingConfig(), Path({str(tmp_path)!r}) / 'run', ['a', 'b'])\n"
        "t.log_chunk(0, {'loss': np.zeros((2, 3))}); t.close()\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('jax', 'tensorboardX', 'tensorboard', 'wandb'))\n"
        "print(bad)\n"
    )
    repo = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(repo), os.environ.get("PYTHONPATH", "")]))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=repo, timeout=60, check=False)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


# ---------------------------------------------------------------------------------- checks
@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"wandb_project": ""}, "tracking.wandb_project: must not be empty, got ''"),
        ({"wandb_project": "   "}, "tracking.wandb_project: must not be empty, got '   '"),
        ({"wandb_project": "a/b"}, "tracking.wandb_project: must not contain '/' (W&B refuses them), got 'a/b'"),
        ({"wandb_project": "x" * 129}, "tracking.wandb_project: must be at most 128 characters"),
        ({"tensorboard": 1}, "tracking.tensorboard: must be true or false, got 1"),
        ({"wandb": "false"}, "tracking.wandb: must be true or false, got 'false'"),
    ],
)
def test_config_refuses_bad_values_naming_the_key(kwargs, message):
    with pytest.raises(ValueError) as err:
        TrackingConfig(**kwargs)
    assert str(err.value).startswith(message)


def test_config_defaults_are_off():
    cfg = TrackingConfig()
    assert (cfg.tensorboard, cfg.wandb, cfg.wandb_project, cfg.enabled) == (False, False, "jaxrl_delay", False)
    with pytest.raises(AttributeError):
        cfg.tensorboard = True  # frozen


def test_log_chunk_refuses_wrong_shapes_and_out_of_order_chunks(tmp_path):
    tracker = open_tracker(TrackingConfig(), tmp_path, LABELS)
    with pytest.raises(ValueError, match=r"'loss' must have shape \(n_runs=2, n_episodes\), got \(3, 2\)"):
        tracker.log_chunk(0, {"loss": np.zeros((3, 2))})
    with pytest.raises(ValueError, match="'loss' covers 2 episodes, the others 3"):
        tracker.log_chunk(0, {"return": np.zeros((2, 3)), "loss": np.zeros((2, 2))})
    tracker.log_chunk(0, {"loss": np.zeros((2, 3))})
    with pytest.raises(ValueError, match="episode 2 is before 3"):
        tracker.log_chunk(2, {"loss": np.zeros((2, 3))})
    tracker.log_chunk(5, {"loss": np.zeros((2, 1))})  # a gap is fine
    tracker.close()
    tracker.close()  # twice is fine
    with pytest.raises(RuntimeError, match="closed"):
        tracker.log_chunk(6, {"loss": np.zeros((2, 1))})
    with pytest.raises(ValueError, match="duplicates"):
        open_tracker(TrackingConfig(), tmp_path, ["a", "a"])


# ---------------------------------------------------------------------------------- W&B
def read_wandb_history(wandb_file: Path) -> dict[str, list[tuple[int, float]]]:
    """The history rows of an offline run's .wandb file (a LevelDB-format log of Record protos)."""
    from wandb.proto import wandb_internal_pb2 as pb

    data = wandb_file.read_bytes()
    ident, magic, _version = struct.unpack("<4sHB", data[:7])
    assert (ident, magic) == (b":W&B", 0xBEE1), "not a W&B transaction log"
    block, pos, pending, records = 32768, 7, b"", []
    while pos + 7 <= len(data):
        if block - pos % block < 7:  # a record header never straddles a block: the rest is padding
            pos += block - pos % block
            continue
        _crc, length, kind = struct.unpack("<IHB", data[pos : pos + 7])
        pos += 7
        if kind == 0 and length == 0:
            break
        pending += data[pos : pos + length]
        pos += length
        if kind in (1, 4):  # FULL or LAST fragment: the record is complete
            records.append(pending)
            pending = b""
    history: dict[str, list[tuple[int, float]]] = {}
    for raw in records:
        rec = pb.Record()
        rec.ParseFromString(raw)
        if rec.WhichOneof("record_type") != "history":
            continue
        for item in rec.history.item:
            key = item.key or "/".join(item.nested_key)
            if not key.startswith("_"):
                history.setdefault(key, []).append((rec.history.step.num, json.loads(item.value_json)))
    return history


def test_wandb_offline_run_holds_every_episode_per_run_and_skips_nan(tmp_path, monkeypatch):
    wandb = pytest.importorskip("wandb", reason="wandb is optional (not a test dependency); install it to run this check")
    for var in ("WANDB_CONFIG_DIR", "WANDB_CACHE_DIR", "WANDB_DATA_DIR"):
        monkeypatch.setenv(var, str(tmp_path / "home" / var))  # keep wandb out of ~
    out = tmp_path / "run"
    with open_tracker(TrackingConfig(wandb=True, wandb_project="test_tracking"), out, LABELS) as tracker:
        tracker.log_chunk(0, CHUNK_0)
        tracker.log_chunk(3, CHUNK_1)
    # wandb's service finishes writing the offline file shortly after run.finish() returns; its
    # shutdown (what happens at process exit) waits for that.
    wandb.teardown()

    assert not (out / "tensorboard").exists()
    files = glob.glob(str(out / "wandb" / "offline-run-*" / "run-*.wandb"))
    assert len(files) == 1, files
    history = read_wandb_history(Path(files[0]))
    assert sorted(history) == sorted(f"{label}/train/{m}" for label in LABELS for m in ("mean_reward", "loss"))
    for run, label in enumerate(LABELS):
        for metric in ("mean_reward", "loss"):
            assert history[f"{label}/train/{metric}"] == expected(run, metric), (label, metric)
    assert [s for s, _ in history[f"{LABELS[0]}/train/loss"]] == [1, 2, 3, 4, 5]
