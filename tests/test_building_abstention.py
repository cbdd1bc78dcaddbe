"""Abstention on env=building: the margin chosen per run on synthetic validation draws by the
benchmark's own rule (mean 100 (1 - max(J1, J2))), then scored on the held-out records beside the
final policy; configs refused naming their key."""

from __future__ import annotations

import dataclasses
import json

import jax.numpy as jnp
import numpy as np
import pytest

from conftest import require_records, run_and_restore
from jaxrl_delay.physics.ground_motion import GroundMotion, scale
from jaxrl_delay.run import benchmark_criteria, config, contract, runner, structural_experiment
from jaxrl_delay.run.episodes import validation_windows

MARGINS = [0.0, 0.001, 0.01, 0.1]
# The 3-story smoke shrunk to seconds: 100-step episodes, two seeds at one delay, one short record at
# two intensities (one rollout program), two validation draws.
TINY = ["experiment=benchmark_3story", "env.episode_steps=100", "grid.seeds=[0,1]", "grid.delays=[0.02]",
        "train.slots=2", "train.chunk_slots=1", "eval.every_slots=1", "eval.chance_level=false",
        "env.records=[Kobe]", "env.intensities=[[0.5,1.0]]", "figures=false",
        f"abstain.margins=[{','.join(map(str, MARGINS))}]", "abstain.validation_motions=2"]
STRUCTURAL = ("J1", "J2", "J3", "J4", "J5", "J6")
NAMES = STRUCTURAL + ("J11", "J12", "J13", "J14", "J15", "J16")


def test_margins_validate_for_a_continuous_learner_on_a_building(hydra_compose):
    cfg = hydra_compose(["experiment=benchmark_3story", "abstain.margins=[0.0,0.001,0.01,0.1]"])
    building, env_config, *_ = structural_experiment.validate_building(cfg)
    assert building.name == "ohtori_3story" and list(cfg.abstain.margins) == MARGINS
    windows = validation_windows(cfg.ground_motion, env_config, 2)
    assert windows.shape == (2, env_config.episode_steps, 3)  # 0.01 s steps of the draws' 0.005 s samples


@pytest.mark.parametrize("overrides, key", [
    (["abstain.margins=[-0.1]"], "abstain.margins"),
    (["abstain.margins=[inf]"], "abstain.margins"),  # never acting is always a candidate
    (["abstain.margins=[0.1]", "abstain.validation_motions=0"], "abstain.validation_motions"),
    (["abstain.margins=[0.1]", "abstain.validation_intensities=[]"], "abstain.validation_intensities"),
    (["abstain.margins=[0.1]", "abstain.validation_intensities=[1.0,0.0]"], "abstain.validation_intensities"),
    (["abstain.margins=[0.1]", "abstain.validation_intensities=[0.5,0.5]"], "abstain.validation_intensities"),
    # The validation draws are sampled every 0.005 s, which no 0.007 s control step holds whole.
    (["abstain.margins=[0.1]", "env.control_dt=0.007", "grid.delays=[0.0]"], "abstain.margins"),
    (["abstain.margins=[0.1]", "agent=dqn", "methods=one_step"], "agent.learner"),
    (["abstain.margins=[0.1]", "residual=lqr_tuned"], "(residual|abstain.margins)"),
    (["abstain.margins=[0.1]", "methods.names=[filtered]"], "methods.names"),
])
def test_abstention_configs_that_cannot_run_are_refused_naming_the_key(hydra_compose, overrides, key):
    cfg = hydra_compose(["experiment=benchmark_3story", *overrides])
    with pytest.raises(config.ConfigError, match=key.replace(".", r"\.")):
        structural_experiment.validate_building(cfg)


def test_the_sampling_refusal_is_abstentions_own(hydra_compose):
    """Without margins the same control step passes validation (build refuses it for training)."""
    cfg = hydra_compose(["experiment=benchmark_3story", "env.control_dt=0.007", "grid.delays=[0.0]"])
    structural_experiment.validate_building(cfg)


def test_validation_draws_must_match_the_envs_ground_windows(hydra_compose):
    """The build's check: params built on a record sampled at the control step (one sample per step)
    cannot take the validation draws (two per step)."""
    from jaxrl_delay.run.episodes import check_validation_sampling as _check_validation_sampling

    cfg = hydra_compose(["experiment=benchmark_3story"])
    building, env_config, *_ = structural_experiment.validate_building(cfg)
    t = np.arange(400) * env_config.control_dt
    coarse = GroundMotion(dt=env_config.control_dt, acceleration=np.sin(2 * np.pi * t), name="coarse")
    params = benchmark_criteria.make_params(building, coarse, env_config)
    with pytest.raises(config.ConfigError, match=r"abstain\.margins"):
        _check_validation_sampling(env_config, params)


@pytest.fixture(scope="module")
def finished(hydra_compose, tmp_path_factory):
    """The tiny abstaining run end to end, then its trained state from the checkpoint:
    ``(out_dir, results, prep, training)``."""
    require_records()
    work = tmp_path_factory.mktemp("building_abstention")
    results, prep, training = run_and_restore(hydra_compose(TINY), work)
    return work / "run", results, prep, training


def _calibration(results):
    return results["evaluations"][next(iter(results["evaluations"]))]["calibration"]


@pytest.mark.slow
def test_the_run_writes_calibrated_criteria_beside_the_final_ones(finished):
    out, results, prep, _ = finished
    on_disk = json.loads((out / "results.json").read_text())
    crit, n_runs = on_disk["criteria"], len(on_disk["runs"])
    labels = [c["label"] for c in crit["columns"]]
    assert labels == ["Kobe x0.5", "Kobe x1"]
    for block in ("final", "calibrated"):
        assert len(crit[block]) == n_runs and all(len(row) == len(labels) for row in crit[block])
        assert all(set(j) == set(NAMES) for row in crit[block] for j in row)
        assert len(crit["drift_profile"][block]) == n_runs
    fractions = np.asarray(crit["acting_fraction"]["calibrated"])
    assert fractions.shape == (n_runs, len(labels)) and np.all((fractions >= 0) & (fractions <= 1))
    assert "final" not in crit["acting_fraction"]  # the greedy policy always acts
    cal = _calibration(on_disk)
    assert cal["candidates"] == [None, *sorted(MARGINS, reverse=True)] and cal["validation_motions"] == 2
    assert len(cal["chosen"]) == n_runs
    assert np.asarray(cal["validation_j1"]).shape == (n_runs, len(cal["candidates"]), 2)

    from jaxrl_delay.run.results_table import read

    frame = read(out / "results.csv")
    abstaining = frame[frame["policy"] == "abstaining"]
    held = abstaining[abstaining["protocol"] == "held_out"]
    assert len(held) == n_runs * len(labels) * (len(NAMES) + 1)  # the J rows and the acting fraction
    assert set(held["record"]) == set(labels) and np.all(np.isfinite(held["value"]))
    margins = abstaining[abstaining["metric"] == "margin"]
    assert sorted(margins["value"]) == sorted(contract.chosen_margins(cal).tolist())
    md = (out / "results.md").read_text()
    assert "abstaining with its validated margin" in md and "| acting_fraction |" in md
    assert md.count("max over records") >= 2


@pytest.mark.slow
def test_the_chosen_margin_has_the_best_validation_score_and_never_acting_scores_zero(finished):
    """The selection itself: each run's chosen candidate is the first maximum of its scores, each
    score is the mean over the draws of 100 (1 - max(J1, J2)), and never acting is J1 = J2 = 1."""
    _, results, prep, _ = finished
    cal = _calibration(results)
    scores, chosen = np.asarray(cal["validation_score"]), np.asarray(cal["chosen"])
    j1, j2 = np.asarray(cal["validation_j1"]), np.asarray(cal["validation_j2"])
    runs = np.arange(prep.n_runs)
    assert np.all(j1[:, 0] == 1.0) and np.all(j2[:, 0] == 1.0) and np.all(scores[:, 0] == 0.0)
    np.testing.assert_allclose(scores, (100 * (1 - np.maximum(j1, j2))).mean(axis=-1), rtol=1e-12, atol=1e-12)
    assert np.array_equal(chosen, np.argmax(scores, axis=1))
    assert np.all(scores[runs, chosen] == scores.max(axis=1)) and np.all(scores[runs, chosen] >= 0)
    # A chosen margin must lower the worse of J1 and J2 on average over the draws (ties go to never act).
    acting = chosen > 0
    assert np.all(np.maximum(j1, j2)[runs, chosen].mean(axis=-1)[acting] < 1.0)
    # Where it never acts, it is the uncontrolled building on every held-out column.
    crit = results["criteria"]
    for i in runs[~acting]:
        assert all(row[k] == 1.0 for row in crit["calibrated"][i] for k in STRUCTURAL)
        assert crit["acting_fraction"]["calibrated"][i] == [0.0] * len(crit["columns"])


@pytest.mark.slow
def test_never_acting_is_exactly_the_uncontrolled_building(finished):
    """Margin inf: J1 = J2 = 1 exactly on the validation draws (score 0) and on a held-out record,
    where the rollout commands no force at all and its drift profile is the uncontrolled one."""
    _, _, prep, training = finished
    exp, n = prep.exp, prep.n_runs
    params = training.state.learner.params
    windows = validation_windows(prep.cfg.ground_motion, exp.env_config, 2)
    found = benchmark_criteria.validation_scores(prep.abstaining_fn, params, np.array([np.inf, np.inf]), windows,
                                                  prep.run_params.env, n)
    assert np.all(found["validation_score"] == 0.0)
    assert np.all(found["validation_j1"] == 1.0) and np.all(found["validation_j2"] == 1.0)
    never = benchmark_criteria.calibrated_policy(exp.train_spec.learner.abstain, params, np.full(n, np.inf))
    crit = benchmark_criteria.learner_criteria(exp, {"calibrated": never}, n)
    for row in crit["calibrated"]:
        assert all(j[k] == 1.0 for j in row for k in STRUCTURAL)
        assert all(j["J11"] == 0.0 and j["J13"] == 0.0 and j["J14"] == 0.0 for j in row)
    assert crit["acting_fraction"]["calibrated"] == [[0.0] * len(exp.held_out)] * n
    assert crit["drift_profile"]["calibrated"] == [crit["drift_profile"]["uncontrolled"]] * n


@pytest.mark.slow
def test_zero_force_on_a_validation_draw_is_a_zero_action_rollout(finished):
    """The validation's zero-force reference (margin inf) is the building with no force: the same
    peaks as a policy that outputs zero, in a program of its own."""
    _, _, prep, training = finished
    exp = prep.exp
    w = validation_windows(prep.cfg.ground_motion, exp.env_config, 1)[0]
    padded = prep.run_params.seed.shape[0]
    batch = prep.run_params.env.replace(ground_windows=jnp.broadcast_to(w, (padded,) + w.shape))
    never = prep.abstaining_fn(training.state.learner.params, jnp.full((padded,), jnp.inf), batch)
    zeros = benchmark_criteria.make_peak_evaluator(exp.env, lambda p, obs: jnp.zeros(exp.env.action_dim))(
        training.state.learner.params, batch)
    for key in ("peak_drift_ratio", "peak_absolute_acceleration"):
        np.testing.assert_allclose(np.asarray(never[key]), np.asarray(zeros[key]), rtol=1e-6)
    assert np.all(np.asarray(never["peak_force"]) == 0.0) and np.all(np.asarray(never["acting_fraction"]) == 0.0)


@pytest.mark.slow
def test_the_margins_are_chosen_on_validation_draws_alone(finished):
    """Scaling every held-out record changes no chosen margin: the records are not looked at."""
    _, results, prep, training = finished
    louder = dataclasses.replace(prep.exp, held_out=[
        dataclasses.replace(c, intensity=3 * c.intensity, motion=scale(c.motion, 3.0)) for c in prep.exp.held_out])
    again = dataclasses.replace(prep, exp=louder)
    records = runner.record_params(again)
    evaluations = runner.final_evaluation(again, training, records)
    runner.calibrate_abstention(again, training, records, evaluations)
    cal = next(iter(evaluations.values()))["calibration"]
    assert np.asarray(cal["chosen"]).tolist() == _calibration(results)["chosen"]
    np.testing.assert_array_equal(np.asarray(cal["validation_score"]), np.asarray(_calibration(results)["validation_score"]))


# (J1, J2) of runs 0 and 1 at each margin, on every draw: what a stand-in abstaining evaluator returns
# (binary fractions of powers of two, so that every ratio and tie is exact).
STAND_IN = {0.1: ((0.75, 0.75), (1.125, 1.0)),
            0.01: ((0.5, 0.75), (1.0625, 1.25)),  # run 0: ties 0.1 (the worse of the two 0.75): 0.1 wins
            0.001: ((0.875, 0.9375), (1.0, 1.0)),  # run 1: ties never acting (score 0): never act wins
            0.0: ((0.25, 1.25), (0.5, 1.0078125))}  # the best mean of J1 and J2, the worse of the two above 1


def _stand_in_evaluator(margin, batch):
    """Peaks [-, m/s^2] of a fake abstaining policy: margin inf gives the draw's own zero-force
    scale, every other margin that times :data:`STAND_IN`'s factors."""
    margin = np.asarray(margin, np.float64)
    base = 2.0 ** np.round(np.log2(np.abs(np.asarray(batch.ground_windows)).max(axis=(1, 2))))  # per draw
    factors = np.ones((len(margin), 2))
    for i, m in enumerate(margin[:2]):
        for key, pair in STAND_IN.items():
            if np.isclose(m, key, rtol=1e-6, atol=0):
                factors[i] = pair[i]
    zeros = np.zeros(len(margin))
    return {"peak_drift_ratio": 1e-3 * base * factors[:, 0], "peak_absolute_acceleration": base * factors[:, 1],
            "peak_force": zeros, "mean_reward": zeros, "acting_fraction": np.where(np.isinf(margin), 0.0, 1.0)}


@pytest.mark.slow
def test_the_score_is_the_worse_of_j1_and_j2_and_ties_go_to_the_more_cautious(finished):
    """With a stand-in evaluator whose J1, J2 are known: run 0 takes 0.1 (the first of the two
    margins at max(J1, J2) = 0.75), run 1 never acts (no margin lowers the worse of the two)."""
    _, _, prep, training = finished
    assert prep.n_runs == 2
    stand_in = dataclasses.replace(prep, abstaining_fn=lambda params, margin, batch: _stand_in_evaluator(margin, batch))
    records = runner.record_params(stand_in)
    evaluations = runner.final_evaluation(stand_in, training, records)
    runner.calibrate_abstention(stand_in, training, records, evaluations)
    cal = next(iter(evaluations.values()))["calibration"]
    candidates = cal["candidates"]
    assert candidates == [None, 0.1, 0.01, 0.001, 0.0]
    expected = [[0.0] + [100 * (1 - max(STAND_IN[m][i])) for m in candidates[1:]] for i in range(2)]
    np.testing.assert_array_equal(cal["validation_score"], expected)
    assert cal["chosen"].tolist() == [1, 0]
    assert contract.chosen_margins(cal).tolist() == [0.1, np.inf]


@pytest.mark.slow
def test_an_abstaining_policy_that_always_acts_scores_as_the_final_one(finished):
    """Margin -inf acts at every step (no advantage is below it): through the same criteria path,
    its J rows on the held-out records are the final greedy policy's."""
    _, results, prep, training = finished
    exp, n = prep.exp, prep.n_runs
    always = benchmark_criteria.calibrated_policy(exp.train_spec.learner.abstain, training.state.learner.params,
                                                   np.full(n, -np.inf))
    crit = benchmark_criteria.learner_criteria(exp, {"calibrated": always}, n)
    assert crit["acting_fraction"]["calibrated"] == [[1.0] * len(exp.held_out)] * n
    for mine, final in zip(crit["calibrated"], results["criteria"]["final"]):
        for a, b in zip(mine, final):
            assert a == pytest.approx(b, rel=1e-5, abs=1e-12)
