"""env=building in the main app: the 3-story smoke end to end, the J criteria checked against an
independent host simulation, configs refused naming their key, the study configs composed."""

import json
from pathlib import Path

import jax
import numpy as np
import pytest

from conftest import require_records, run_in_folder
from jaxrl_delay.run import benchmark_criteria, config, structural_experiment

ROOT = Path(__file__).resolve().parents[1]
STRUCTURAL = ("J1", "J2", "J3", "J4", "J5", "J6")
NAMES = STRUCTURAL + ("J11", "J12", "J13", "J14", "J15", "J16")


@pytest.fixture(scope="module")
def smoke(hydra_compose, tmp_path_factory):
    """The 3-story smoke run from a temporary working folder: ``(cfg, out_dir, results)``."""
    require_records()
    cfg = hydra_compose(["experiment=benchmark_3story", "env.records=[El Centro,Kobe,Northridge]"])
    work = tmp_path_factory.mktemp("building_smoke")
    return cfg, work / "run", run_in_folder(cfg, work)


def _table(out_dir):
    from jaxrl_delay.run.results_table import read

    return read(out_dir / "results.csv")


def test_the_smoke_writes_j_rows_for_every_record_and_policy(smoke):
    cfg, out, results = smoke
    assert {p.name for p in out.iterdir()} >= {"results.json", "results.csv", "results.md"}
    on_disk = json.loads((out / "results.json").read_text())
    assert on_disk["kind"] == "building" and on_disk["building"]["name"] == "ohtori_3story"
    labels = [c["label"] for c in on_disk["criteria"]["columns"]]
    assert labels == ["El Centro x0.5", "El Centro x1", "El Centro x1.5", "Kobe x0.5", "Kobe x1",
                      "Northridge x0.5", "Northridge x1"]
    frame = _table(out)
    held = frame[frame["protocol"] == "held_out"]
    n_runs = len(results["runs"])
    learned = held[held["learner"] == "td3"]
    assert len(learned) == n_runs * len(labels) * len(NAMES)
    for method in ("lqg", "lqr_full_state"):
        rows = held[held["method"] == method]
        assert len(rows) == len(cfg.grid.delays) * len(labels) * len(NAMES), method
        assert set(rows["record"]) == set(labels) and set(rows["metric"]) == set(NAMES)
    assert np.all(np.isfinite(held["value"]))
    # Best of training is selected on the synthetic reference, never on a held-out record.
    best = frame[frame["policy"] == "best"]
    assert set(best["protocol"]) == {"training_reference"} and "peak_drift_ratio" in set(best["metric"])
    md = (out / "results.md").read_text()
    assert "| J1 |" in md and "max over records" in md and "LQG" in md and "El Centro x1.5" in md


def test_the_smoke_keeps_drift_profiles_and_draws_their_figure(smoke):
    """One peak drift ratio per story beside every J row, whose maximum gives that row's J1; the
    profiles add nothing to results.csv; the folder holds the figure."""
    from jaxrl_delay.run import results_table

    cfg, out, results = smoke
    assert (out / "fig_drift_profile.png").stat().st_size > 0
    crit, n_floors = results["criteria"], results["building"]["n_floors"]
    profiles, n_columns = crit["drift_profile"], len(crit["columns"])
    baseline_profiles = crit["baselines"]["drift_profile"]

    def check(rows, profile_rows, unc_profiles):
        assert len(profile_rows) == n_columns
        for j, profile, unc in zip(rows, profile_rows, unc_profiles):
            assert len(profile) == n_floors and all(p >= 0 for p in profile)
            assert j["J1"] == pytest.approx(max(profile) / max(unc), rel=1e-12)

    unc = profiles["uncontrolled"]
    check(crit["uncontrolled"], unc, unc)
    for rows, profile_rows in zip(crit["final"], profiles["final"], strict=True):
        check(rows, profile_rows, unc)
    for method in ("lqg", "lqr_full_state"):
        assert set(baseline_profiles[method]) == {str(d) for d in cfg.grid.delays}
        for delay, rows in crit["baselines"][method].items():
            check(rows, baseline_profiles[method][delay], unc)
    older = {**results, "criteria": {k: v for k, v in crit.items() if k != "drift_profile"}}
    older["criteria"]["baselines"] = {k: v for k, v in crit["baselines"].items() if k != "drift_profile"}
    assert results_table.rows(older) == results_table.rows(results)


def test_uncontrolled_structural_criteria_are_exactly_one(smoke):
    frame = _table(smoke[1])
    uncontrolled = frame[(frame["method"] == "uncontrolled") & frame["metric"].isin(STRUCTURAL)]
    assert len(uncontrolled) > 0 and (uncontrolled["value"] == 1.0).all()


class _Replay:
    """A host controller that commands a recorded force history, one row per control step."""

    def __init__(self, forces):
        self.forces = np.asarray(forces, np.float64)

    def reset(self):
        self.k = 0

    def command(self, y):
        k, self.k = self.k, self.k + 1
        return self.forces[k] if k < len(self.forces) else np.zeros(self.forces.shape[1])


def test_a_learners_j1_matches_a_host_resimulation_of_its_forces(smoke):
    """J1 of a delayed run on El Centro x1, as results.json has it, against criteria on the host
    simulation (float64, building_response) of the force history its JAX rollout applied."""
    from jaxrl_delay.physics.response import simulate_building
    from jaxrl_delay.physics.criteria import criteria
    from jaxrl_delay.run import runner

    cfg, out, results = smoke
    prep = runner.prepare(cfg, out)
    training = runner.start_training(prep, log=lambda *_: None)  # the final state, from the checkpoint
    assert training.episodes_done == prep.exp.n_slots
    exp = prep.exp
    index = next(r.index for r in exp.runs if r.delay > 0)
    column_index = [c.label for c in exp.held_out].index("El Centro x1")
    column = exp.held_out[column_index]
    dt = exp.env_config.control_dt
    steps = benchmark_criteria.record_steps(column.motion, dt)
    record_config = benchmark_criteria.dataclasses.replace(exp.env_config, episode_steps=steps)
    env = benchmark_criteria.make_env(exp.plant, record_config)
    reference = exp.env_params[exp.runs[index].delay]
    params = benchmark_criteria.make_params(exp.plant, column.motion, record_config,
                                                      exp.runs[index].delay).replace(
        sensor_scale=reference.sensor_scale, reward_scale=reference.reward_scale)
    learner = jax.tree.map(lambda x: np.asarray(x)[index:index + 1], jax.device_get(training.state.learner.params))
    batch = jax.tree.map(lambda x: np.asarray(x)[None], params)
    (_, forces), _, _ = benchmark_criteria.make_history_rollout(env, exp.train_spec.learner.greedy)(learner, batch)
    forces = np.asarray(forces)[0]
    assert np.abs(forces).max() > 0  # the policy acts, so the check is not trivially J1 = 1
    host = simulate_building(exp.plant, column.motion, _Replay(forces), dt)
    uncontrolled = simulate_building(exp.plant, column.motion, None, dt)
    b = exp.plant
    cut = benchmark_criteria.first_samples
    expected = criteria(cut(host, steps), cut(uncontrolled, steps), np.diag(b.mass), b.story_heights, 4)["J1"]
    reported = results["criteria"]["final"][index][column_index]["J1"]
    assert reported == pytest.approx(expected, rel=1e-4)
    assert reported != pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("overrides, key", [
    (["agent=dqn", "methods=one_step"], "agent.learner"),
    (["env.accelerometer_floors=[1,4]"], "env.accelerometer_floors"),
    (["env.accelerometer_floors=[0]"], "env.accelerometer_floors"),
    (["env.drift_stories=[5]"], "env.drift_stories"),
    (["abstain.margins=[-0.1]"], "abstain.margins"),  # allowed on a building, but not negative
    (["methods.names=[filtered]"], "methods.names"),
    (["grid.delays=[0.0,0.015]"], "grid.delays"),
    (["env.building=ohtori_4story"], "env.building"),
    (["env.records=[Hachinohe]"], "env.records"),
    (["env.intensities=[[1.0]]"], "env.intensities"),
    (["ground_motion=default"], "ground_motion.source"),
    (["env.devices_per_story=[1,1]"], "env.devices_per_story"),
])
def test_bad_building_configs_are_refused_naming_the_key(hydra_compose, overrides, key):
    cfg = hydra_compose(["experiment=benchmark_3story", *overrides])
    with pytest.raises(config.ConfigError, match=key.replace(".", r"\.")):
        structural_experiment.validate_building(cfg)


def test_pending_observation_appends_the_commands_in_flight(hydra_compose):
    cfg = hydra_compose(["experiment=benchmark_3story", "observe=pending"])
    building, env_config, *_ = structural_experiment.validate_building(cfg)
    env = benchmark_criteria.make_env(building, env_config)
    assert env_config.observe_pending and env_config.d_max_steps == 2
    assert env.observation_size == env.n_sensors + 2 * building.n_devices


def test_predicted_observation_appends_the_predicted_state(hydra_compose):
    cfg = hydra_compose(["experiment=benchmark_3story", "agent=sac", "methods=one_step", "observe=predicted"])
    building, env_config, *_ = structural_experiment.validate_building(cfg)
    env = benchmark_criteria.make_env(building, env_config)
    assert env_config.observe_predicted and not env_config.observe_pending and not env_config.residual
    assert env.observation_size == env.n_sensors + 2 * building.n_floors
    # The abstaining learner may observe it too (its zero-force rollout keeps the estimator running).
    structural_experiment.validate_building(hydra_compose(["experiment=benchmark_3story", "agent=sac", "methods=one_step", "observe=predicted",
                                                "abstain.margins=[0.0,0.1]"]))


@pytest.mark.parametrize("experiment, building, devices, floors", [
    ("benchmark_20story", "ohtori_20story", 25, (3, 7, 11, 15, 19)),
    ("benchmark_8story", "eight_story", 3, (1, 3, 5, 7)),
])
def test_the_study_experiments_compose_and_validate(hydra_compose, experiment, building, devices, floors):
    cfg = hydra_compose([f"experiment={experiment}"])
    assert config.is_building(cfg) and not config.is_structural(cfg)
    b, env_config, learner, _, n_slots, columns = structural_experiment.validate_building(cfg)
    assert b.name == building and b.n_devices == devices and env_config.accelerometer_floors == floors
    assert list(cfg.grid.delays) == [0.0, 0.01, 0.02, 0.05] and len(cfg.grid.seeds) == 5
    assert str(cfg.agent.learner) == "td3" and type(learner).__name__ == "TD3Config"
    assert env_config.d_max_steps == 5 and [env_config.delay_steps(d) for d in cfg.grid.delays] == [0, 1, 2, 5]
    assert [spec.label for spec, _ in columns] == ["El Centro", "Kobe", "Northridge"]
    assert n_slots == cfg.train.slots


def test_the_sample_lqg_row_on_the_20story():
    """The sample LQG row: only on the 20-story layout; on the 20-story preset, at 0 and 20 ms, its
    uncontrolled run (the substep path) matches the runs' own uncontrolled building, and its
    controlled response is the sample loop's on the plant's exact model with the modal design."""
    import types

    from jaxrl_delay.baselines import sample_lqg
    from jaxrl_delay.envs.structural import BuildingEnvConfig
    from jaxrl_delay.physics.benchmark_model import model_from_plant
    from jaxrl_delay.physics.ground_motion import GroundMotion
    from jaxrl_delay.physics.presets import benchmark_building

    assert not benchmark_criteria.has_twenty_story_layout(benchmark_building("ohtori_3story"))
    plant = benchmark_building("ohtori_20story")
    assert benchmark_criteria.has_twenty_story_layout(plant)
    t = np.arange(1601) * 0.005  # 8 s at 0.005 s: two record samples per control step
    motion = GroundMotion(dt=0.005, acceleration=2.0 * np.sin(2 * np.pi * 0.8 * t) * np.exp(-0.3 * t), name="test")
    column = benchmark_criteria.Column("test", 1.0, motion)
    config = BuildingEnvConfig(control_dt=0.01, episode_steps=100, d_max_steps=2)
    exp = types.SimpleNamespace(plant=plant, env_config=config, env_params={0.0: None, 0.02: None},
                                held_out=[column])
    rows = benchmark_criteria.sample_lqg_responses(plant, [column], {d: config.delay_steps(d) for d in (0.0, 0.02)},
                                                   config.control_dt)
    steps = benchmark_criteria.record_steps(motion, 0.01)
    model = model_from_plant(plant)
    unc = benchmark_criteria.uncontrolled_response(exp, column)
    mine = sample_lqg.simulate_sample_lqg(model, None, motion).response
    np.testing.assert_allclose(mine.displacement[:steps], unc.displacement, rtol=0,
                               atol=1e-9 * np.abs(unc.displacement).max())
    controller = sample_lqg.design_sample_lqg(sample_lqg.modal_design_model(model))
    for delay, d in ((0.0, 0), (0.02, 2)):
        (r,) = rows[delay]
        ref = sample_lqg.simulate_sample_lqg(model, controller, motion, noise_seed=benchmark_criteria.EVAL_SEED,
                                             delay_steps=d).response
        assert r.displacement.shape == (steps, 20) and r.device_force.shape == (steps, 25)
        np.testing.assert_array_equal(r.displacement, ref.displacement[:steps])
        j = benchmark_criteria.score(plant, r, unc, 5)
        assert 0 < j["J1"] < 1 and j["J16"] == 5
    assert not np.array_equal(rows[0.0][0].device_force, rows[0.02][0].device_force)
