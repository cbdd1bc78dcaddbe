"""The runner's stages in process: progress settings change no number, synthetic motions are
drawn inside the program, the per-chunk callbacks, the NaN check and streamed checkpoints."""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from jaxrl_delay.run import checkpoint, runner
from jaxrl_delay.run.config import check_known_keys, register

ROOT = Path(__file__).resolve().parents[1]
SYNTHETIC = ["experiment=generalisation", "eval.records=[]", "env.episode_steps=120", "grid.seeds=[0,1]",
             "grid.delays=[0.0,0.3]", "agent=dqn", "methods=one_step", "train.slots=10", "agent.buffer_transitions=480",
             "eval.every_slots=5", "eval.chance_level=false", "eval.lqr=false", "figures=false"]


def make_cfg(overrides):
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="config", overrides=overrides)
    check_known_keys(cfg)
    return OmegaConf.to_object(cfg)


def train_in_process(overrides, out_dir, callbacks=None):
    return train_config_in_process(make_cfg(overrides), out_dir, callbacks)


def train_config_in_process(cfg, out_dir, callbacks=None):
    """Prepare and train the typed config ``cfg`` in this process: ``(prep, training)``."""
    prep = runner.prepare(cfg, out_dir)
    training = runner.start_training(prep, log=lambda *_: None)
    runner.train(prep, training, callbacks=[runner.evaluate_greedy] if callbacks is None else callbacks,
                 log=lambda *_: None)
    return prep, training


def leaves(tree):
    return [np.asarray(x) for x in jax.tree.leaves(tree)]


@pytest.fixture(scope="module")
def synthetic_chunked(tmp_path_factory):
    return {n: train_in_process([*SYNTHETIC, f"train.chunk_slots={n}"], tmp_path_factory.mktemp(f"c{n}"))
            for n in (1, 10)}


@pytest.mark.slow
def test_chunk_size_changes_no_number_with_synthetic_motions(synthetic_chunked):
    (_, one), (_, ten) = synthetic_chunked[1], synthetic_chunked[10]
    for a, b in zip(leaves(one.state), leaves(ten.state)):
        assert np.array_equal(a, b, equal_nan=True)
    assert one.history.keys() == ten.history.keys()
    for key in one.history:
        assert np.array_equal(one.history[key], ten.history[key], equal_nan=True), key
    assert one.chunks_done == 10 and ten.chunks_done == 2  # chunks stop at the evaluation points
    assert list(one.history["eval_episode"]) == [5, 10]


@pytest.mark.slow
def test_every_episode_trains_on_a_fresh_motion(synthetic_chunked):
    _, training = synthetic_chunked[10]
    # Every episode of every run met a different ground motion (the peaks of the response differ).
    peaks = training.history["peak_displacement"]
    assert all(len(set(np.round(row, 9))) == row.size for row in peaks)
    # Runs with different seeds draw different motions; the two delays of one seed share theirs.
    assert not np.array_equal(peaks[0], peaks[2])


def test_synthetic_draws_are_scaled_to_the_configured_pga():
    prep = runner.prepare(make_cfg([*SYNTHETIC, "ground_motion.scale_to_pga=2.5"]), "/tmp/unused-jaxrl-delay")
    spec = prep.exp.train_spec
    params = jax.tree.map(lambda x: x[0], prep.run_params.env)
    for k in range(3):
        drawn = spec.episode_params(jax.random.PRNGKey(k), params).ground_windows
        assert float(np.abs(drawn).max()) == pytest.approx(2.5, rel=1e-6)


@pytest.mark.slow
def test_callbacks_see_every_chunk_in_order(tmp_path):
    seen = []
    base = [*SYNTHETIC, "experiment=smoke", "ground_motion=default", "train.chunk_slots=3"]
    train_in_process(base, tmp_path, callbacks=[lambda prep, tr, chunk: seen.append(
        (chunk.first_episode, chunk.n_episodes, tr.episodes_done, chunk.metrics["mean_reward"].shape))])
    assert seen == [(0, 3, 3, (4, 3)), (3, 2, 5, (4, 2)), (5, 3, 8, (4, 3)), (8, 2, 10, (4, 2))]


@pytest.mark.slow
def test_a_non_finite_loss_stops_training_naming_the_run_and_episode(synthetic_chunked):
    prep, training = synthetic_chunked[10]
    metrics = {k: np.array(v[:, 4:6]) for k, v in training.history.items() if not k.startswith("eval")}
    metrics["loss"][3, 1] = np.nan
    chunk = runner.Chunk(first_episode=4, n_episodes=2, metrics=metrics, seconds=0.0)
    with pytest.raises(runner.TrainingDiverged, match=r"non-finite loss .* run one_step\|0.3s\|seed1 at episode 5"):
        runner.check_finite(prep, training, chunk)


@pytest.mark.slow
def test_checkpoint_round_trip_is_bit_identical_and_sharded(synthetic_chunked, tmp_path):
    prep, training = synthetic_chunked[10]
    path = tmp_path / "state.ckpt"
    size = checkpoint.save(path, training.state, {"episodes_done": 10}, training.history)
    assert size == path.stat().st_size
    state, meta, history = checkpoint.load(path, training.state)
    assert meta == {"episodes_done": 10}
    for a, b in zip(leaves(state), leaves(training.state)):
        assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
    for key in training.history:
        assert np.array_equal(history[key], training.history[key], equal_nan=True)
    assert len(jax.tree.leaves(training.state)[0].sharding.device_set) == len(jax.local_devices())


@pytest.mark.slow
def test_a_failed_checkpoint_write_keeps_the_old_checkpoint(synthetic_chunked, tmp_path):
    _, training = synthetic_chunked[10]
    path = tmp_path / "state.ckpt"
    checkpoint.save(path, training.state, {"episodes_done": 10}, {})
    before = path.read_bytes()
    broken = {"a": np.zeros(3), "b": object()}  # not an array: the write fails half way
    with pytest.raises(Exception):
        checkpoint.save(path, broken, {"episodes_done": 11}, {})
    assert path.read_bytes() == before
    with pytest.raises(ValueError, match="not a jaxrl_delay checkpoint"):
        (tmp_path / "junk.ckpt").write_bytes(b"hello")
        checkpoint.load(tmp_path / "junk.ckpt", training.state)
