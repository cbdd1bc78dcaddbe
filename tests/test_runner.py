"""The main job end to end: smoke run, resume after a kill, no recomputation, config errors."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from jaxrl_delay.run.config import ConfigError, check_known_keys, register
from jaxrl_delay.run.structural_experiment import build

ROOT = Path(__file__).resolve().parents[1]
TINY = [
    "experiment=smoke",
    "env.episode_steps=200",
    "grid.seeds=[0]",
    "grid.delays=[0.0,0.5]",
    "train.slots=4",
    "train.chunk_slots=1",
    "figures=false",
]


def run_main(args, out_dir, timeout=600, **kw):
    cmd = [sys.executable, "-m", "jaxrl_delay", *args, f"hydra.run.dir={out_dir}"]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout, **kw)


def final_numbers(out_dir):
    results = json.loads((Path(out_dir) / "results.json").read_text())
    return {rec: block["final"] for rec, block in results["evaluations"].items()}


@pytest.mark.slow
def test_smoke_experiment_writes_every_output(tmp_path):
    out = tmp_path / "smoke"
    proc = run_main(["experiment=smoke"], out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "episodes of 400 steps]" in proc.stdout and "env-steps/s" in proc.stdout  # progress is shown
    for name in ("config_resolved.yaml", "versions.json", "learning_curves.csv", "results.md", "results.csv",
                 "results.json", "fig_responses.png", "fig_training_reward.png", "fig_filters.png"):
        assert (out / name).stat().st_size > 0, name
    resolved = OmegaConf.load(out / "config_resolved.yaml")
    assert resolved.name == "smoke" and list(resolved.methods.names) == ["one_step", "filtered"]
    from jaxrl_delay.run.results_table import COLUMNS, read

    table = read(out / "results.csv")
    assert tuple(table.columns) == COLUMNS
    assert set(table.env) == {"StructuralControl-v0"} and set(table.delay_unit) == {"s"}
    peaks = table[table.metric == "peak_displacement"]
    runs = 2 * 3 * 2  # methods x delays x seeds
    for policy in ("final", "best", "chance"):
        assert (peaks[(peaks.learner == "dqn") & (peaks.policy == policy)].shape[0]) == runs, policy
    reference = set(peaks[peaks.learner != "dqn"].method)
    assert reference == {"uncontrolled", "lqr", "lqr_no_predictor", "clairvoyant", "lqr_tuned", "lqr_tuned_continuous"}
    assert peaks[peaks.method == "uncontrolled"].shape[0] == 3  # one per delay (the same structure)
    # The reports read the table: it holds every number of results.json, exactly.
    from jaxrl_delay.run.results_table import rows

    expected = rows(json.loads((out / "results.json").read_text()))
    assert len(table) == len(expected)
    np.testing.assert_array_equal(table["value"].to_numpy(float), [r["value"] for r in expected])
    assert list(table["method"]) == [r["method"] for r in expected]
    results = json.loads((out / "results.json").read_text())
    for delay, b in next(iter(results["evaluations"].values()))["bounds"].items():
        # No causal controller beats the record known in advance; the tuned LQR never does harm on it.
        for name in ("lqr_tuned", "lqr_tuned_continuous"):
            assert b["clairvoyant"]["peak_displacement"] <= b[name]["peak_displacement"] + 1e-12, delay
            assert b[name]["peak_displacement"] <= b["uncontrolled_peak_displacement"] * (1 + 1e-9), delay
    md = (out / "results.md").read_text()
    for needle in ("Peak Dis.", "Peak Vel.", "Peak Acc.", "one-step DQN", "filtered DQN", "LQR without predictor", "chance level",
                   "best of training", "4.39 / 2.36 / 46.1", "Paired comparisons", "clairvoyant bound",
                   "tuned LQR", "tuned LQR (0) to clairvoyant (1)", "above the tuned LQR"):
        assert needle in md, needle
    assert "causal bound" not in md and "between bounds" not in md  # the tuned LQR is a baseline, not a bound
    curves = (out / "learning_curves.csv").read_text().splitlines()
    assert len(curves) - 1 == 12 * 6  # runs x episodes


@pytest.mark.slow
def test_finished_run_is_not_recomputed(tmp_path):
    out = tmp_path / "done"
    assert run_main(TINY, out).returncode == 0
    stamp = (out / "results.json").stat().st_mtime_ns
    proc = run_main(TINY, out)
    assert proc.returncode == 0
    assert "not recomputed" in proc.stdout
    assert (out / "results.json").stat().st_mtime_ns == stamp


class Interrupted(Exception):
    pass


@pytest.mark.slow
def test_interrupted_run_resumes_to_identical_numbers(tmp_path):
    """Stop after the second chunk's checkpoint (in process, so no race with a kill), then rerun the
    command: it resumes from the checkpoint and ends with the numbers of an uninterrupted run."""
    from jaxrl_delay.run import runner

    reference = tmp_path / "uninterrupted"
    assert run_main(TINY, reference).returncode == 0
    out = tmp_path / "interrupted"

    def stop_after_two(prep, training, chunk):
        if training.chunks_done == 2:
            raise Interrupted

    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = OmegaConf.to_object(compose(config_name="config", overrides=TINY))
    with pytest.raises(Interrupted):
        runner.run_experiment(cfg, out, log=lambda *_: None,
                              callbacks=[runner.evaluate_greedy, runner.save_checkpoint, stop_after_two])
    assert (out / "checkpoint.ckpt").exists() and not (out / "results.json").exists()
    resumed = run_main(TINY, out)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "resumed from" in resumed.stdout and "episode 2/4" in resumed.stdout
    assert final_numbers(out) == final_numbers(reference)


@pytest.fixture(scope="module")
def hydra_compose():
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        yield lambda overrides: compose(config_name="config", overrides=overrides)


def to_object(cfg):
    check_known_keys(cfg)
    return OmegaConf.to_object(cfg)


@pytest.mark.parametrize(
    "overrides, key",
    [
        (["env.episode_steps=many"], "env.episode_steps"),
        (["env.no_such_key=1"], "no_such_key"),
        (["+agent.dropout=0.5"], "dropout"),
        (["methods.names=[sarsa]"], "sarsa"),  # not a method
    ],
)
def test_hydra_refuses_wrong_types_and_unknown_keys(hydra_compose, overrides, key):
    with pytest.raises(Exception, match=key):
        to_object(hydra_compose(overrides))


@pytest.mark.parametrize(
    "overrides, key",
    [
        (["grid.delays=[0.0,100.0]"], "grid.delays"),
        (["grid.delays=[0.005]"], "whole number"),
        (["grid.seeds=[]"], "grid.seeds"),
        (["agent.train_every=7"], "agent.train_every"),
        (["agent.batch_size=0"], "agent.batch_size"),
        (["env.force_penalty=-1"], "env.force_penalty"),
        (["target.filter_threshold=1.5"], "target.filter_threshold"),
        (["structure.preset=null", "structure.mass=-5", "structure.period=0.3", "structure.damping_ratio=0.01"],
         "structure.mass"),
        (["structure.preset=null", "structure.mass=2000", "structure.stiffness=1e6", "structure.damping=-3"],
         "structure.damping"),
        (["env.n_actions=0"], "env.n_actions"),
        (["train.slots=0"], "train.slots"),
    ],
)
def test_impossible_values_are_refused_by_key(hydra_compose, overrides, key):
    cfg = to_object(hydra_compose(["experiment=smoke", *overrides]))
    with pytest.raises((ConfigError, ValueError), match=key.replace(".", r"\.")):
        build(cfg)


def test_bad_value_exits_with_a_message_before_compiling(tmp_path):
    proc = run_main(["experiment=smoke", "grid.delays=[0.0,50.0]"], tmp_path / "bad", timeout=120)
    assert proc.returncode == 2
    assert "grid.delays" in proc.stderr and "50.0" in proc.stderr
    assert not (tmp_path / "bad" / "checkpoint.ckpt").exists()


def test_malformed_record_is_refused_with_its_path(tmp_path):
    bad = tmp_path / "broken.AT2"
    bad.write_text("PEER\nx\nUNITS OF G\nNPTS= 3, DT= .01 SEC\n0.1 0.2\n")
    proc = run_main(["experiment=smoke", f"ground_motion.source={bad}"], tmp_path / "out", timeout=120)
    assert proc.returncode == 2
    assert "broken.AT2" in proc.stderr and "3" in proc.stderr


@pytest.mark.slow
def test_submitit_local_runs_a_ready_sweep_and_writes_its_table(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    sweep_dir = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "jaxrl_delay", "-m", "--config-dir", "sweeps", "--config-name", "target_scaling",
           *TINY, "train.slots=2", "grid.delays=[0.0]", "methods.names=[filtered]", "eval.chance_level=false",
           "hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10", f"hydra.sweep.dir={sweep_dir}"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = sorted(sweep_dir.glob("*/results.json"))
    assert len(results) == 2, list(sweep_dir.rglob("*"))
    scalings = sorted(OmegaConf.load(p.parent / "config_resolved.yaml").target.scaling for p in results)
    assert scalings == ["none", "sum"]
    # The sweep's callback collected both jobs into one table, paired against target.scaling=sum.
    table = (sweep_dir / "sweep.md").read_text()
    assert "2 of 2 jobs finished" in table and "reference job `target.scaling=sum`" in table
    assert sum(line.startswith("| target.scaling=") for line in table.splitlines()) == 2


@pytest.mark.slow
def test_generalisation_protocol_trains_on_fresh_draws_and_scores_held_out(tmp_path):
    from conftest import require_records

    require_records()
    out = tmp_path / "gen"
    args = ["experiment=generalisation", "env.episode_steps=200", "grid.seeds=[0]", "grid.delays=[0.0]",
            "methods.names=[one_step]", "train.slots=3", "agent.buffer_transitions=400", "figures=false",
            "eval.chance_level=false", "eval.lqr=false", "agent.epsilon_start=0.0", "agent.epsilon_end=0.0",
            "agent.learning_starts_slots=5"]
    proc = run_main(args, out, env={**os.environ, "JAXRL_DELAY_RECORDS": str(ROOT.parent / "shared" / "data" / "records")})
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads((out / "results.json").read_text())
    protocols = sorted(b["protocol"] for b in results["evaluations"].values())
    assert protocols == ["held_out"] * 3 + ["training_reference"]
    assert "held-out (never used in training or selection)" in (out / "results.md").read_text()
    # No exploration and no learning: the same greedy policy every episode, so episodes differ only
    # if their motions do.
    import csv

    rows = list(csv.DictReader(open(out / "learning_curves.csv")))
    peaks = {row["peak_displacement"] for row in rows}
    assert len(peaks) == 3


def test_a_missing_record_is_a_one_line_error_naming_the_key_and_path(tmp_path):
    missing = tmp_path / "nowhere" / "RSN0_MISSING.AT2"
    proc = run_main(["experiment=smoke", f"eval.records=[{missing}]"], tmp_path / "out", timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    (line,) = [x for x in proc.stderr.splitlines() if x.strip()]
    assert line.startswith("error: eval.records[0]:") and str(missing) in line
    proc = run_main(["experiment=smoke", f"ground_motion.source={missing}"], tmp_path / "out2", timeout=120)
    assert proc.returncode == 2 and "ground_motion.source" in proc.stderr and str(missing) in proc.stderr
    assert not (tmp_path / "out" / "checkpoint.ckpt").exists()
