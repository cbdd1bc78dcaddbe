"""Abstention with a residual on env=building (agent.residual_on=lqg): abstaining is a zero
correction, so the LQG acts alone. Never correcting is scored as the LQG: on the validation draws
against the zero-force building of a program without the base law, and on a held-out record as the
``lqg`` row's own response."""

from __future__ import annotations

import dataclasses
import shutil

import jax.numpy as jnp
import numpy as np
import pytest

from conftest import require_records, run_and_restore, run_in_folder
from jaxrl_delay.envs.structural import make_env
from jaxrl_delay.run import benchmark_criteria as be
from jaxrl_delay.run import runner
from jaxrl_delay.run.episodes import validation_windows

pytestmark = pytest.mark.slow  # every test reads the module's end-to-end run

MARGINS = [0.0, 0.001, 0.01, 0.1]
# The 3-story shrunk to seconds, as in test_building_abstention: 100-step episodes, two seeds at one
# delay, one short record at two intensities, two validation draws each at full and half intensity;
# TD3 correcting the LQG.
TINY = ["experiment=benchmark_3story", "residual=lqg", "env.episode_steps=100", "grid.seeds=[0,1]",
        "grid.delays=[0.02]", "train.slots=2", "train.chunk_slots=1", "eval.every_slots=1",
        "eval.chance_level=false", "env.records=[Kobe]", "env.intensities=[[0.5,1.0]]", "figures=false",
        f"abstain.margins=[{','.join(map(str, MARGINS))}]", "abstain.validation_motions=2",
        "abstain.validation_intensities=[1.0,0.5]"]
NAMES = ("J1", "J2", "J3", "J4", "J5", "J6", "J11", "J12", "J13", "J14", "J15", "J16")


@pytest.fixture(scope="module")
def finished(hydra_compose, tmp_path_factory):
    """The tiny abstaining residual run end to end, then its trained state from the checkpoint:
    ``(results, prep, training, out_dir)``."""
    require_records()
    work = tmp_path_factory.mktemp("building_residual_abstention")
    results, prep, training = run_and_restore(hydra_compose(TINY), work)
    assert prep.exp.env.residual
    return results, prep, training, work / "run"


def _zero_action(env):
    return lambda params, obs: jnp.zeros((env.action_dim,), jnp.float32)


def test_never_correcting_is_scored_as_the_lqg_on_the_validation_draws(finished):
    """The never-correct candidate's J1 and J2 on each draw are the LQG's (a zero action in the
    residual env) over the zero-force building's, the latter from the plain env (no base law in its
    program): below 1, so never correcting no longer scores 0."""
    results, prep, training, _ = finished
    exp, n = prep.exp, prep.n_runs
    cal = results["evaluations"][next(iter(results["evaluations"]))]["calibration"]
    j1, j2 = np.asarray(cal["validation_j1"]), np.asarray(cal["validation_j2"])
    plain = make_env(exp.plant, dataclasses.replace(exp.env_config, residual=False))
    padded = prep.run_params.seed.shape[0]
    params = training.state.learner.params
    windows = validation_windows(prep.cfg.ground_motion, exp.env_config, 2, (1.0, 0.5))
    assert j1.shape == (n, len(MARGINS) + 1, 4) and cal["validation_intensities"] == [1.0, 0.5]
    np.testing.assert_array_equal(np.asarray(windows[2:]), 0.5 * np.asarray(windows[:2]))  # the same draws, halved
    for k, w in enumerate(windows):
        batch = prep.run_params.env.replace(ground_windows=jnp.broadcast_to(w, (padded,) + w.shape))
        lqg = be.make_peak_evaluator(exp.env, _zero_action(exp.env))(params, batch)
        uncontrolled = be.make_peak_evaluator(plain, _zero_action(plain))(params, batch)
        for got, key in ((j1, "peak_drift_ratio"), (j2, "peak_absolute_acceleration")):
            want = np.asarray(lqg[key], np.float64)[:n] / np.asarray(uncontrolled[key], np.float64)[:n]
            np.testing.assert_allclose(got[:, 0, k], want, rtol=1e-6)
    assert np.all(j1[:, 0] < 1.0)  # the LQG lowers the peak drift on every draw
    scores = np.asarray(cal["validation_score"])
    np.testing.assert_allclose(scores[:, 0], (100 * (1 - np.maximum(j1[:, 0], j2[:, 0]))).mean(axis=-1), rtol=1e-12)
    assert np.array_equal(np.asarray(cal["chosen"]), np.argmax(scores, axis=1))


def test_a_run_that_never_corrects_is_the_lqg_row_on_every_record(finished):
    """Margin inf through the criteria path: every run's J rows and drift profile are the ``lqg``
    row's at its delay, exactly, and it corrects at none of the steps; so are the written calibrated
    rows of every run that chose never to correct."""
    results, prep, training, _ = finished
    exp, n = prep.exp, prep.n_runs
    responses = be.baseline_responses(exp)
    lqg = be.baseline_criteria(exp, responses)
    never = be.calibrated_policy(exp.train_spec.learner.abstain, training.state.learner.params, np.full(n, np.inf))
    crit = be.learner_criteria(exp, {"calibrated": never}, n, base=responses[be.LQG])
    for run, row, profile in zip(exp.runs, crit["calibrated"], crit["drift_profile"]["calibrated"]):
        assert row == lqg[be.LQG][str(run.delay)] and all(set(j) == set(NAMES) for j in row)
        assert profile == lqg["drift_profile"][be.LQG][str(run.delay)]
        assert max(j["J1"] for j in row) < 1.0
    assert crit["acting_fraction"]["calibrated"] == [[0.0] * len(exp.held_out)] * n
    written = results["criteria"]
    chosen = np.asarray(results["evaluations"][next(iter(results["evaluations"]))]["calibration"]["chosen"])
    for i in np.flatnonzero(chosen == 0):
        assert written["calibrated"][i] == written["baselines"][be.LQG][str(exp.runs[i].delay)]
        assert written["acting_fraction"]["calibrated"][i] == [0.0] * len(exp.held_out)


def test_an_abstaining_residual_that_always_corrects_scores_as_the_final_one(finished):
    """Margin -inf corrects at every step: its held-out J rows are the greedy residual policy's."""
    results, prep, training, _ = finished
    exp, n = prep.exp, prep.n_runs
    always = be.calibrated_policy(exp.train_spec.learner.abstain, training.state.learner.params,
                                  np.full(n, -np.inf))
    crit = be.learner_criteria(exp, {"calibrated": always}, n, base=be.baseline_responses(exp)[be.LQG])
    assert crit["acting_fraction"]["calibrated"] == [[1.0] * len(exp.held_out)] * n
    for mine, final in zip(crit["calibrated"], results["criteria"]["final"]):
        for a, b in zip(mine, final):
            assert a == pytest.approx(b, rel=1e-5, abs=1e-12)


def test_the_results_page_says_abstaining_falls_back_to_the_lqg(finished):
    *_, out = finished
    md = (out / "results.md").read_text()
    assert "corrects the LQG only where" in md and "zero correction" in md
    assert "never correcting is the LQG row" in md and "| acting_fraction |" in md


def test_a_finished_run_chooses_its_margins_again_from_its_checkpoint(finished, hydra_compose, tmp_path):
    """The abstention's keys act after training only: the finished run's checkpoint resumes under
    other validation intensities (no training again), its final policies score as before, and its
    validation scores at full intensity are the first run's; a training key still refuses it."""
    results, prep, _, out = finished
    (tmp_path / "run").mkdir()
    shutil.copy(out / runner.CHECKPOINT, tmp_path / "run")  # a new folder: finished results are never recomputed
    cfg = hydra_compose([o for o in TINY if not o.startswith("abstain.validation_intensities")])  # [1.0]
    again = runner.prepare(cfg, tmp_path / "run")
    assert again.fingerprint == prep.fingerprint
    assert runner.start_training(again, log=lambda *_: None).episodes_done == prep.exp.n_slots
    assert list(cfg.abstain.validation_intensities) == [1.0]
    rerun = run_in_folder(cfg, tmp_path)
    assert rerun["criteria"]["final"] == results["criteria"]["final"]
    first, second = (r["evaluations"][next(iter(r["evaluations"]))]["calibration"] for r in (results, rerun))
    assert second["validation_intensities"] == [1.0]
    np.testing.assert_array_equal(np.asarray(second["validation_j1"]), np.asarray(first["validation_j1"])[:, :, :2])
    other = runner.prepare(hydra_compose([*TINY, "agent.tau=0.01"]), tmp_path / "run")
    with pytest.raises(RuntimeError, match="written by a different config"):
        runner.start_training(other, log=lambda *_: None)


def test_a_finished_run_is_scored_again_on_other_records_from_its_checkpoint(finished, hydra_compose, tmp_path):
    """A building trains on synthetic motions only, so its held-out records are an after-training
    key: the checkpoint resumes under other records (here the fault-parallel Kobe component, which
    no benchmark column is) and the policies are scored there."""
    results, prep, _, out = finished
    (tmp_path / "run").mkdir()
    shutil.copy(out / runner.CHECKPOINT, tmp_path / "run")
    cfg = hydra_compose([*TINY, "env.records=[Kobe FP]", "env.intensities=[[0.5]]"])
    assert runner.prepare(cfg, tmp_path / "run").fingerprint == prep.fingerprint
    rerun = run_in_folder(cfg, tmp_path)
    assert [c["label"] for c in rerun["criteria"]["columns"]] == ["Kobe FP x0.5"]
    assert rerun["building"]["records"][0]["pga"] != results["building"]["records"][0]["pga"]
    assert all(len(row) == 1 and 0 < row[0]["J1"] < 10 for row in rerun["criteria"]["final"])
