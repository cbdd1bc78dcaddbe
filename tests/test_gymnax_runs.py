"""env=gymnax through the one stack: every method on delayed classic-control envs, the results table,
checkpoint and resume, the chance level, the config checks and the classic-control report."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

gymnax = pytest.importorskip("gymnax", reason="gymnax is not installed (pip install -e '.[gymnax]')")

from test_runner_stages import make_cfg  # noqa: E402

from jaxrl_delay.run import runner  # noqa: E402
from jaxrl_delay.run.config import ConfigError  # noqa: E402
from jaxrl_delay.run.results_table import COLUMNS, read  # noqa: E402

# A tiny classic-control grid: 4 segments of 100 steps, an evaluation every 2, learning from the second.
TINY = ["experiment=classic_control", "grid.seeds=[0]", "grid.delays=[0,3]", "train.env_steps=400",
        "env.segment_steps=100", "eval.every_slots=2", "train.chunk_slots=2", "env.eval_episodes=2",
        "env.final_eval_episodes=3", "agent.learning_starts_slots=1", "agent.batch_size=16", "agent.hidden=[16,16]",
        "env.filter.n_states=64", "env.filter.horizon=100", "figures=false"]


def run(overrides, out_dir, **kw):
    return runner.run_experiment(make_cfg(overrides), out_dir, log=lambda *_: None, **kw)


def finals(results):
    return {rec: block["final"] for rec, block in results["evaluations"].items()}


@pytest.fixture(scope="module")
def cartpole(tmp_path_factory):
    out = tmp_path_factory.mktemp("cartpole")
    return out, run([*TINY, "methods.names=[one_step,n_step,delay_shifted,filtered]"], out)


@pytest.mark.slow
def test_every_method_trains_on_delayed_cartpole_and_writes_the_table(cartpole):
    out, results = cartpole
    assert results["kind"] == "gymnax" and results["env"] == "CartPole-v1" and results["delay_unit"] == "steps"
    methods = ["one_step", "n_step", "delay_shifted", "filtered"]
    assert sorted((r["method"], r["delay"]) for r in results["runs"]) == sorted((m, d) for m in methods for d in (0, 3))
    table = read(out / "results.csv")
    assert tuple(table.columns) == COLUMNS
    final = table[(table.policy == "final") & (table.metric == "return")]
    assert len(final) == 8 and set(final.delay_unit) == {"steps"} and set(final.record) == {"eval_episodes"}
    assert np.all((final.value >= 1) & (final.value <= 500))
    assert set(table.policy) == {"final", "best", "chance"}
    # The table holds exactly what results.json holds.
    assert list(final.value) == results["evaluations"]["eval_episodes"]["final"]["return"]
    # The filter: measured without delay and shifted by it.
    f0, f3 = results["filters"]["0"], results["filters"]["3"]
    assert f3["weights"] == [0.0] * 3 + f0["weights"] and f3["start_index"] == f0["start_index"] + 3
    md = (out / "results.md").read_text() if (out / "results.md").exists() else None
    assert md is None  # run_experiment writes results; the report is the command line's (or analysis')
    for name in ("config_resolved.yaml", "versions.json", "learning_curves.csv", "checkpoint.ckpt"):
        assert (out / name).exists(), name
    versions = json.loads((out / "versions.json").read_text())
    assert {"cpu", "git_commit", "date_utc", "jax"} <= set(versions)


@pytest.mark.slow
def test_chance_level_scores_different_untrained_networks(cartpole):
    """Each run's chance level is the best of as many *different* untrained networks as there were
    evaluations, each scored on its evaluation's keys; it is not the initial network's best."""
    out, results = cartpole
    prep = runner.prepare(make_cfg([*TINY, "methods.names=[one_step,n_step,delay_shifted,filtered]"]),
                          out.parent / "again")
    k = len(results["eval_slots"])
    untrained = runner._untrained_params(prep.exp, prep.run_params.seed, k)
    first = np.asarray(untrained["params"]["Dense_0"]["kernel"])  # (runs, k, inputs, width)
    assert not np.allclose(first[:, 0], first[:, 1])  # different networks, not one scored k times
    scores = np.stack([np.asarray(prep.metrics_fn(
        {"params": {n: {p: v[:, j] for p, v in layer.items()} for n, layer in untrained["params"].items()}},
        prep.run_params.env, j)["return"])[: prep.n_runs] for j in range(k)], axis=1)
    chance = results["evaluations"]["eval_episodes"]["chance"]["return"]
    assert np.array_equal(scores.max(axis=1), np.asarray(chance, np.float32).astype(scores.dtype))


@pytest.mark.slow
def test_a_progress_setting_changes_no_number_and_a_finished_folder_is_kept(tmp_path):
    base = [*TINY, "methods.names=[one_step]"]
    a = run(base, tmp_path / "a")
    b = run([*base, "train.chunk_slots=1", "train.checkpoint_every_chunks=3"], tmp_path / "b")
    assert finals(a) == finals(b)
    again = run(base, tmp_path / "c")
    assert again["evaluations"] == a["evaluations"]  # same config and seed: the same numbers
    before = {n: (tmp_path / "a" / n).read_bytes() for n in ("results.json", "results.csv", "config_resolved.yaml")}
    assert run(base, tmp_path / "a")["evaluations"] == a["evaluations"]
    assert {n: (tmp_path / "a" / n).read_bytes() for n in before} == before


class Interrupted(Exception):
    pass


@pytest.mark.slow
def test_an_interrupted_gymnax_run_resumes_to_identical_numbers(tmp_path):
    """Stop after the second chunk's checkpoint (in process: no race with a kill), rerun: it resumes
    from the checkpoint and ends with the numbers of an uninterrupted run."""
    base = [*TINY, "methods.names=[one_step,filtered]", "train.chunk_slots=1"]
    reference = run(base, tmp_path / "reference")

    def stop_after_two(prep, training, chunk):
        if training.chunks_done == 2:
            raise Interrupted

    with pytest.raises(Interrupted):
        run(base, tmp_path / "run", callbacks=[runner.evaluate_greedy, runner.save_checkpoint, stop_after_two])
    assert (tmp_path / "run" / "checkpoint.ckpt").exists() and not (tmp_path / "run" / "results.json").exists()
    lines = []
    resumed = runner.run_experiment(make_cfg(base), tmp_path / "run", log=lines.append)
    assert any("resumed from" in line and "segment 2/4" in line for line in lines)
    assert finals(resumed) == finals(reference)
    assert resumed["evaluations"]["eval_episodes"]["best"] == reference["evaluations"]["eval_episodes"]["best"]


@pytest.mark.slow
@pytest.mark.parametrize("env_id, noop", [("Acrobot-v1", 1), ("MountainCar-v0", 1)])
def test_other_classic_control_envs_train(tmp_path, env_id, noop):
    results = run([*TINY, f"env.id={env_id}", f"env.noop_action={noop}", "agent=dqn", "methods=one_step", "observe=pending"], tmp_path)
    final = np.array(results["evaluations"]["eval_episodes"]["final"]["return"])
    assert final.shape == (2,) and np.all(np.isfinite(final))
    assert np.all(final < 0) and np.all(final >= -500)  # -1 per step, at most the 200/500-step limit


@pytest.mark.parametrize("change, key", [
    (["env.id=CartPole-v9"], "env.id"),
    (["env.id=Pendulum-v1"], "agent.learner"),  # a Box env needs td3 or sac
    (["grid.delays=[0,500]"], "grid.delays"),
    (["grid.delays=[-1]"], "grid.delays"),
    (["grid.delays=[1.5]"], "grid.delays"),
    (["train.env_steps=450"], "train.env_steps"),
    (["agent.train_every=7"], "agent.train_every"),
    (["env.noop_action=2"], "env.noop_action"),
    (["observe=predicted"], "observe"),
    (["env.filter.perturbed_action=5"], "env.filter.perturbed_action"),
    (["eval.records=[x.AT2]"], "eval.records"),
])
def test_impossible_gymnax_configs_are_refused_naming_the_key(change, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        runner.build_experiment(make_cfg([*TINY, *change]))


def test_hydra_refuses_a_bad_choice_naming_the_key():
    with pytest.raises(Exception, match="filter.source"):
        make_cfg([*TINY, "env.filter.source=guess"])
    with pytest.raises(Exception, match="magic"):
        make_cfg([*TINY, "methods.names=[one_step,magic]"])


def test_an_env_without_a_filter_is_refused_before_training():
    """Acrobot's sparse reward has no finite response filter under random play (measured with the
    default probe): a clear error. (With a few dozen states, noise can make one.)"""
    with pytest.raises(ConfigError, match=r"env\.filter\.horizon=200.*does not fall below"):
        runner.build_experiment(make_cfg([*TINY, "env.id=Acrobot-v1", "env.noop_action=1", "agent=dqn", "methods=filtered",
                                          "env.filter.n_states=1024", "env.filter.horizon=200"]))


@pytest.mark.slow
def test_the_issue_command_writes_the_results_table(tmp_path):
    """The command line from a folder outside the clone: runs, and writes results.csv and results.md."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "jaxrl_delay", "env=gymnax", "env.id=CartPole-v1", "grid.delays=[0,5]",
           "grid.seeds=[0,1]", "train.env_steps=2000", "env.segment_steps=100", "agent.learning_starts_slots=2",
           "eval.every_slots=10", "env.final_eval_episodes=5", f"hydra.run.dir={out}"]
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    table = read(out / "results.csv")
    assert tuple(table.columns) == COLUMNS and set(table.env) == {"CartPole-v1"}
    md = (out / "results.md").read_text()
    assert "| delay [steps] | method | final return | best of training | chance level |" in md
    assert (out / "fig_learning_curves.png").stat().st_size > 0


@pytest.mark.slow
def test_the_classic_control_report_reads_finished_runs(cartpole, tmp_path):
    from jaxrl_delay.analysis import classic_control

    out, results = cartpole
    study = tmp_path / "study" / "CartPole-v1"
    (study / "paper").mkdir(parents=True)
    for name in ("results.csv", "results.json"):
        (study / "paper" / name).write_bytes((out / name).read_bytes())
    k = len(results["eval_slots"])
    np.savez(study / "paper" / "figure_data.npz", eval_env_steps=np.arange(1, k + 1) * 200,
             eval_return=np.ones((len(results["runs"]), k)))
    studies = classic_control.write(tmp_path / "study", figures=True)
    rows = classic_control.summary_rows("CartPole-v1", studies["CartPole-v1"])
    table = read(out / "results.csv")
    one = next(r for r in rows if r["learner"] == "filtered" and r["delay"] == 3)
    expected = table[(table.method == "filtered") & (table.delay == 3) & (table.policy == "final")
                     & (table.metric == "return")].value
    assert one["final"].mean == pytest.approx(expected.mean())
    md = (tmp_path / "study" / "classic_control.md").read_text()
    assert "## CartPole-v1" in md and "| 3 | filtered DQN |" in md and "filtered DQN − one-step DQN" in md
    assert (tmp_path / "study" / "learning_curves.png").stat().st_size > 0
    # The same runs twice are refused.
    (study / "copy").mkdir()
    for name in ("results.csv", "results.json", "figure_data.npz"):
        (study / "copy" / name).write_bytes((study / "paper" / name).read_bytes())
    with pytest.raises(ValueError, match="already in another CartPole-v1 run folder"):
        classic_control.load(tmp_path / "study")


@pytest.mark.slow
def test_a_gymnax_run_is_tracked_like_a_structural_one(tmp_path):
    """tracking.tensorboard=true: one TensorBoard run per grid run, a scalar per metric and segment,
    the returns of the segments in which an episode ended (NaN ones skipped)."""
    pytest.importorskip("tensorboard", reason="tensorboard reads the event files back (the test extra)")
    from test_tracking import read_scalars

    results = run([*TINY, "agent=dqn", "methods=one_step", "tracking.tensorboard=true"], tmp_path)
    curves = read(tmp_path / "results.csv")  # the run finished and wrote its table
    assert set(curves.env) == {"CartPole-v1"}
    runs = sorted(p.name for p in (tmp_path / "tensorboard").iterdir())
    assert runs == ["one_step_0steps_seed0", "one_step_3steps_seed0"]
    scalars = read_scalars(tmp_path / "tensorboard" / runs[0])
    assert [step for step, _ in scalars["train/epsilon"]] == [0, 1, 2, 3]  # every segment
    assert len(scalars["train/loss"]) == 3  # learning starts after the first segment
    assert 1 <= len(scalars["train/return"]) <= 4 and all(v >= 1 for _, v in scalars["train/return"])
    assert len(results["runs"]) == 2
