"""TD3 and SAC through the one stack: the structural env with continuous force, gymnax Box envs
under delay, the results table, the continuous tuned LQR, and the configs that are refused."""

from __future__ import annotations

import numpy as np
import pytest

from test_runner_stages import make_cfg

from jaxrl_delay.run import runner
from jaxrl_delay.run.config import ConfigError
from jaxrl_delay.run.results_table import read

SMALL = ["agent.hidden=[16,16]", "agent.batch_size=32", "agent.buffer_transitions=1000", "figures=false"]
# The structural env in a few seconds: 100-step episodes, one seed, one delay.
STRUCTURAL = ["experiment=smoke", "env.action=continuous", "env.episode_steps=100", "grid.seeds=[0]",
              "grid.delays=[0.1]", "train.slots=2", "train.chunk_slots=1", "eval.every_slots=1", *SMALL]


def run(overrides, out_dir):
    return runner.run_experiment(make_cfg(overrides), out_dir, log=lambda *_: None)


@pytest.mark.slow
@pytest.mark.parametrize("agent", ["td3", "sac"])
def test_the_structural_env_trains_with_continuous_force(agent, tmp_path):
    results = run([*STRUCTURAL, f"agent={agent}"], tmp_path)
    assert results["learner"] == agent
    table = read(tmp_path / "results.csv")
    learned = table[table.learner == agent]
    assert set(learned.policy) == {"final", "best", "chance"} and np.all(np.isfinite(learned.value))
    force = learned[(learned.policy == "final") & (learned.metric == "peak_force")].value
    assert len(force) == 1 and 0 <= force.iloc[0] <= 10e3 * (1 + 1e-6)  # within the cap [N]
    # Both tuned LQRs, each named, beside the clairvoyant bound; the LQR commands a clipped force.
    references = set(table[table.learner == ""].method)
    assert {"lqr_tuned", "lqr_tuned_continuous", "clairvoyant", "lqr", "uncontrolled"} <= references
    lqr_force = table[(table.method == "lqr") & (table.metric == "peak_force")].value.iloc[0]
    assert 0 < lqr_force <= 10e3 * (1 + 1e-6)


@pytest.mark.slow
def test_an_abstaining_td3_is_calibrated_on_validation_motions(tmp_path):
    """With abstain.margins, a continuous learner's final policy acts only where its critic
    prefers the actor's force to zero by the validated margin; the table's abstaining rows say so."""
    results = run([*STRUCTURAL, "agent=td3", "methods=one_step", "abstain.margins=[0.0,0.5]", "abstain.validation_motions=1",
                   "eval.bounds=false"], tmp_path)
    table = read(tmp_path / "results.csv")
    abstaining = table[table.policy == "abstaining"]
    margin = abstaining[abstaining.metric == "margin"].value.iloc[0]
    assert margin in (0.0, 0.5, float("inf"))
    fraction = abstaining[abstaining.metric == "acting_fraction"].value.iloc[0]
    assert 0.0 <= fraction <= 1.0 and (fraction == 0.0) == (margin == float("inf"))
    calibration = results["evaluations"][next(iter(results["evaluations"]))]["calibration"]
    assert calibration["candidates"][0] is None  # never acting is always a candidate


@pytest.mark.slow
@pytest.mark.parametrize("agent", ["sac", "bpql"])
def test_pendulum_trains_under_delay(agent, tmp_path):
    overrides = ["env=gymnax", "env.id=Pendulum-v1", f"agent={agent}", "grid.delays=[0,2]", "grid.seeds=[0]",
                 "train.env_steps=400", "env.segment_steps=200", "eval.every_slots=1", "train.chunk_slots=1",
                 "env.eval_episodes=2", "env.final_eval_episodes=2", *SMALL]
    results = run(overrides, tmp_path)
    table = read(tmp_path / "results.csv")
    final = table[(table.policy == "final") & (table.metric == "return")]
    assert sorted(final.delay) == [0, 2] and set(final.learner) == {agent}
    # A Pendulum episode (200 steps) returns between about -16.3 per step and 0.
    assert np.all((final.value <= 0) & (final.value >= -16.3 * 200))
    assert results["delay_unit"] == "steps"


def test_the_augmented_state_of_a_box_env_holds_the_actions_in_flight():
    exp = runner.build_experiment(make_cfg(["env=gymnax", "env.id=MountainCarContinuous-v0", "agent=td3", "methods=one_step",
                                            "observe=pending", "grid.delays=[0,4]", "train.env_steps=1000",
                                            *SMALL]))
    assert exp.task.action_dim == 1 and exp.task.observation_size == 2 + 4


@pytest.mark.parametrize("change, key", [
    (["experiment=smoke", "agent=td3", "methods=one_step"], "env.action"),  # the structural env is discrete unless told
    (["experiment=smoke", "agent=dqn", "methods=one_step", "env.action=continuous"], "env.action"),
    (["env=gymnax", "env.id=Pendulum-v1", "agent=dqn", "methods=one_step"], "agent.learner"),
    (["env=gymnax", "env.id=CartPole-v1", "agent=sac", "methods=one_step"], "agent.learner"),
    (["env=gymnax", "env.id=Pendulum-v1", "agent=sac", "methods=one_step", "methods.names=[filtered]"], "methods.names"),
    (["env=gymnax", "env.id=Pendulum-v1", "agent=sac", "methods=one_step", "env.noop_action=[5.0]"], "env.noop_action"),
    (["experiment=smoke", "agent=td3", "methods=one_step", "env.action=continuous", "agent.tau=0"], "agent.tau"),
    (["env=gymnax", "env.id=Pendulum-v1", "agent=bpql", "methods=delay_shifted", "observe=pending", "observe=paper"], "observe"),
    (["env=gymnax", "env.id=Pendulum-v1", "agent=bpql", "methods=delay_shifted", "observe=pending", "methods.names=[one_step]"], "methods.names"),
])
def test_impossible_continuous_configs_are_refused_naming_the_key(change, key):
    with pytest.raises((ConfigError, ValueError), match=key.replace(".", r"\.")):
        runner.build_experiment(make_cfg(change))


class Interrupted(Exception):
    pass


@pytest.mark.slow
def test_an_interrupted_sac_run_resumes_to_identical_numbers(tmp_path):
    """A continuous learner's state (actor, twin critics, targets, temperature, their optimisers)
    goes through the checkpoint: stopped after the first chunk and rerun, it ends with the numbers
    of an uninterrupted run."""
    base = ["env=gymnax", "env.id=Pendulum-v1", "agent=sac", "methods=one_step", "grid.delays=[2]", "grid.seeds=[0]",
            "train.env_steps=600", "env.segment_steps=200", "eval.every_slots=1", "train.chunk_slots=1",
            "env.eval_episodes=2", "env.final_eval_episodes=2", *SMALL]
    reference = run(base, tmp_path / "reference")

    def stop_after_two(prep, training, chunk):
        if training.chunks_done == 2:
            raise Interrupted

    with pytest.raises(Interrupted):
        runner.run_experiment(make_cfg(base), tmp_path / "run", log=lambda *_: None,
                              callbacks=[runner.evaluate_greedy, runner.save_checkpoint, stop_after_two])
    resumed = runner.run_experiment(make_cfg(base), tmp_path / "run", log=lambda *_: None)
    for policy in ("final", "best", "chance"):
        assert resumed["evaluations"]["eval_episodes"][policy] == reference["evaluations"]["eval_episodes"][policy]
