"""The safe learner: the abstaining action rule, the margin validated after training, and its report."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_runner_stages import make_cfg, train_in_process

from jaxrl_delay.analysis import frame, safe_learner
from jaxrl_delay.learn import dqn
from jaxrl_delay.run import evaluate, runner
from jaxrl_delay.run.config import ConfigError
from jaxrl_delay.run.episodes import validation_windows
from jaxrl_delay.run.structural_experiment import zero_force_action

SAFE = ["experiment=generalisation", "eval.records=[]", "agent=safe", "env.episode_steps=120", "grid.seeds=[0,1]",
        "grid.delays=[0.0,0.3]", "train.slots=6", "agent.buffer_transitions=480", "eval.every_slots=3",
        "eval.chance_level=false", "eval.lqr=false", "eval.bounds=false", "figures=false",
        "abstain.validation_motions=2"]


def test_abstaining_greedy_acts_only_on_a_confident_advantage():
    q = jnp.array([1.0, 1.05, 1.2])  # the default (zero force) is action 1; the best, action 2, leads by 0.15
    assert int(dqn.abstaining_greedy(q, 0.0, 1)) == 2
    assert int(dqn.abstaining_greedy(q, 0.1, 1)) == 2  # 0.15 > 0.1 * 1.05
    assert int(dqn.abstaining_greedy(q, 0.2, 1)) == 1  # 0.15 <= 0.2 * 1.05
    assert int(dqn.abstaining_greedy(q, jnp.inf, 1)) == 1
    assert int(dqn.abstaining_greedy(jnp.array([2.0, 2.0, 1.0]), 0.0, 1)) == 1  # a tie goes to the default
    margins = jnp.array([0.0, 0.2])
    assert jax.vmap(dqn.abstaining_greedy, in_axes=(None, 0, None))(q, margins, 1).tolist() == [2, 1]


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    prep, training = train_in_process(SAFE, tmp_path_factory.mktemp("safe"))
    records = runner.record_params(prep)
    evaluations = runner.final_evaluation(prep, training, records)
    runner.calibrate_abstention(prep, training, records, evaluations)
    return prep, training, records, evaluations


@pytest.mark.slow
def test_the_margin_is_the_best_on_validation_and_never_acting_scores_zero(calibrated):
    prep, _, _, evaluations = calibrated
    block = next(iter(evaluations.values()))
    cal = block["calibration"]
    scores, chosen = np.asarray(cal["validation_improvement"]), np.asarray(cal["chosen"])
    assert cal["candidates"][0] is None and cal["candidates"][1:] == sorted(prep.cfg.abstain.margins, reverse=True)
    assert scores.shape == (prep.n_runs, len(cal["candidates"])) and np.all(scores[:, 0] == 0)
    assert np.array_equal(scores[np.arange(prep.n_runs), chosen], scores.max(axis=1))
    assert np.all(scores[np.arange(prep.n_runs), chosen] >= 0)  # never worse than doing nothing on validation
    assert set(block["calibrated"]) >= {"peak_displacement", "acting_fraction"}


@pytest.mark.slow
def test_never_acting_is_the_uncontrolled_structure(calibrated):
    prep, training, records, evaluations = calibrated
    protocol, env_batch, per_delay = next(iter(records.values()))
    padded = prep.run_params.seed.shape[0]
    ev = prep.abstaining_fn(training.state.learner.params, jnp.full((padded,), jnp.inf), env_batch)
    unc = next(iter(prep.exp.reference_rows(records).values()))["uncontrolled"]["peak_displacement"]
    np.testing.assert_allclose(np.asarray(ev["peak_displacement"])[: prep.n_runs], unc, rtol=1e-6)
    assert np.all(np.asarray(ev["acting_fraction"]) == 0)


@pytest.mark.slow
def test_the_calibrated_score_is_what_a_plain_loop_with_the_chosen_margin_gives(calibrated):
    """Recompute one run's abstaining rollout step by step, with the rule written out in NumPy."""
    prep, training, records, evaluations = calibrated
    block = next(iter(evaluations.values()))
    i = 1
    margin = [np.inf, *block["calibration"]["candidates"][1:]][int(block["calibration"]["chosen"][i])]
    params_i = jax.tree.map(lambda x: x[i], training.state.learner.params)
    env_i = jax.tree.map(lambda x: x[i], next(iter(records.values()))[1])
    env, network, zero = prep.exp.env, prep.exp.train_spec.learner.network, zero_force_action(prep.exp)
    step, q_of = jax.jit(env.step), jax.jit(network.apply)
    obs, state = env.reset(None, env_i)
    peak = 0.0
    for _ in range(env.episode_steps):
        q = np.asarray(q_of(params_i, obs), dtype=np.float64)
        best = int(np.argmax(q))
        action = best if q[best] - q[zero] > margin * abs(q[zero]) else zero
        obs, state, _, _, _, info = step(None, state, jnp.int32(action), env_i)
        peak = max(peak, abs(float(info["displacement"][env_i.monitored])))
    assert block["calibrated"]["peak_displacement"][i] == pytest.approx(peak, rel=1e-5)


@pytest.mark.slow
def test_validation_motions_are_fixed_draws_and_not_the_training_reference(calibrated):
    prep = calibrated[0]
    a = validation_windows(prep.cfg.ground_motion, prep.exp.env_config, 3)
    b = validation_windows(prep.cfg.ground_motion, prep.exp.env_config, 3)
    assert np.array_equal(a, b) and a.shape[0] == 3
    assert not np.allclose(a[0], a[1])
    reference = np.asarray(next(iter(prep.exp.env_params.values())).ground_windows)
    assert a.shape[1:] == reference.shape and not any(np.allclose(w, reference) for w in np.asarray(a))


@pytest.mark.slow
def test_abstention_off_leaves_results_without_the_column(tmp_path):
    prep, training = train_in_process([*SAFE, "abstain.margins=[]", "grid.delays=[0.0]", "train.episodes=3"],
                                      tmp_path)
    records = runner.record_params(prep)
    evaluations = runner.final_evaluation(prep, training, records)
    runner.calibrate_abstention(prep, training, records, evaluations)
    assert all("calibrated" not in b for b in evaluations.values())


@pytest.mark.parametrize("override, key", [("abstain.margins=[-0.1]", "abstain.margins"),
                                           ("abstain.margins=[inf]", "abstain.margins"),
                                           ("abstain.validation_motions=0", "abstain.validation_motions")])
def test_impossible_abstention_settings_name_the_key(override, key, tmp_path):
    with pytest.raises(ConfigError, match=key):
        runner.prepare(make_cfg([*SAFE, override]), tmp_path)


@pytest.mark.slow
def test_abstaining_evaluator_matches_the_greedy_one_at_margin_zero_without_ties(calibrated):
    prep, training, records, _ = calibrated
    _, env_batch, _ = next(iter(records.values()))
    padded = prep.run_params.seed.shape[0]
    greedy = prep.metrics_fn(training.state.learner.params, env_batch)
    abstaining = prep.abstaining_fn(training.state.learner.params, jnp.zeros((padded,)), env_batch)
    # Exact ties between float Q-values do not occur here, so margin 0 is the greedy policy.
    np.testing.assert_array_equal(np.asarray(greedy["peak_displacement"]), np.asarray(abstaining["peak_displacement"]))
    assert evaluate.make_abstaining_evaluator is not None


# ----------------------------------------------------------------------------- the report

DELAYS = [0.0, 0.1, 1.0]
UNC = 0.04  # m


def fake_results(calibrated: dict, final: dict, tuned: list, seeds=(0, 1, 2)) -> dict:
    """A held-out job whose records A and B both give ``calibrated[m][i]`` (+ seed on A, - seed on B)."""
    runs = [{"index": i, "method": m, "delay_s": d, "seed": s}
            for i, (m, d, s) in enumerate((m, d, s) for m in calibrated for d in DELAYS for s in seeds)]

    def peaks(table, sign):
        return [UNC * (1 - (table[r["method"]][DELAYS.index(r["delay_s"])] + sign * r["seed"]) / 100) for r in runs]

    bounds = {str(d): {"uncontrolled_peak_displacement": UNC, "clairvoyant": {"peak_displacement": UNC * 0.01},
                       "lqr_tuned": {"peak_displacement": UNC * (1 - c / 100)}} for d, c in zip(DELAYS, tuned)}
    record = lambda sign: {"protocol": "held_out", "uncontrolled": {"peak_displacement": UNC},  # noqa: E731
                           "final": {"peak_displacement": peaks(final, sign)},
                           "calibrated": {"peak_displacement": peaks(calibrated, sign)}, "bounds": bounds}
    reference = {**record(1), "protocol": "training_reference",
                 "calibration": {"chosen": [0 if r["delay_s"] == 1.0 else 3 for r in runs],
                                 "candidates": [None, 0.0, 0.1, 0.2]}}  # 0: never act
    return {"runs": runs, "evaluations": {"synthetic": reference, "A": record(1), "B": record(-1)}, "n_seeds": 3,
            "episodes": 5, "acceleration": "absolute", "agent": "safe", "observe": "paper", "timings": {"total_s": 60.0, "env_steps_per_s": 1e5}}


def test_goal_verdicts_are_read_from_the_runs(tmp_path):
    res = fake_results({"one_step": [95, 40, -1], "delay_shifted": [90, 52, -3]},
                       {"one_step": [95, 30, -80], "delay_shifted": [90, 50, -60]}, tuned=[93, 50, 0])
    (tmp_path / "held_out").mkdir()
    (tmp_path / "held_out" / "results.json").write_text(json.dumps(res))
    md = safe_learner.write_report(tmp_path, None).read_text()
    table = frame.load({"held_out": tmp_path / "held_out"})  # the one loader's long table of the job
    rows = {(r["method"], r["delay_s"]): r for r in safe_learner.goal_rows(table)}
    assert rows[("one_step", 0.0)]["calibrated"].mean == pytest.approx(95)  # +seed on A, -seed on B: mean 95
    assert rows[("one_step", 0.0)]["at_lqr"] and not rows[("delay_shifted", 0.0)]["at_lqr"]
    assert not rows[("one_step", 0.1)]["near_lqr"] and rows[("delay_shifted", 0.1)]["near_lqr"]
    assert rows[("one_step", 1.0)]["no_harm"] and not rows[("delay_shifted", 1.0)]["no_harm"]
    assert rows[("one_step", 1.0)]["at_lqr"] is None  # 1 s is past the short-delay goal
    assert rows[("one_step", 1.0)]["switched_off"] == 1.0 and rows[("one_step", 0.0)]["switched_off"] == 0
    assert "| abstaining one-step DQN | 0.1 | 40.0 | 30.0 [30.0, 30.0] | 50.0 | -10.0 | 0 |" in md  # 40.0: a point
    assert (tmp_path / "safe_learner.png").stat().st_size > 0
    levers = safe_learner.lever_rows(table, None)
    abstention = [r for r in levers if r["lever"].startswith("abstention") and r["delay_s"] == 1.0]
    assert [r["mean_difference"] for r in abstention] == pytest.approx([79, 57])
