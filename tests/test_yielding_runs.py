"""``env=building_yielding``: the learners' family on the yielding frame. Impossible configs are
refused naming the key before anything is built; the ten cases' grounds are the benchmark's
(``nonlinear_sample.case_ground``, read independently from the same files); and a short run (slow)
writes J1-J17 with J7-J10 for every policy, the sample controller's row equal to
``nonlinear_sample.evaluate_ten_cases`` on the same case, and an abstaining residual that never
corrects scored as that row."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import require_ohtori

from jaxrl_delay.run import benchmark_criteria as bench
from jaxrl_delay.run import yielding_experiment as ye
from jaxrl_delay.run.config import ConfigError

BASE = ["env=building_yielding", "ground_motion=synthetic", "agent=td3", "methods=one_step",
        "grid.delays=[0.0,0.02]", "grid.seeds=[0]", "env.episode_steps=200", "train.slots=2", "train.chunk_slots=1",
        "eval.every_slots=1", "agent.hidden=[16,16]", "agent.batch_size=16", "agent.train_every=4",
        "agent.buffer_transitions=1000", "figures=false"]


@pytest.mark.parametrize("override, key", [
    ("env.building=ohtori_3story", "env.building"),
    ("env.devices_per_story=[1,1,1]", "env.devices_per_story"),
    ("env.full_state=true", "env.full_state"),
    ("env.drift_stories=[1]", "env.drift_stories"),
    ("env.actuator_lag_s=0.02", "env.actuator_lag_s"),
    ("env.reward_criteria=normed", "env.reward_criteria"),
    ("env.control_dt=0.02", "env.control_dt"),
    ("env.accelerometer_floors=[0,4]", "env.accelerometer_floors"),
    ("residual=lqg", "residual"),
    ("observe=predicted", "observe"),
    ("agent.train_every=7", "agent.train_every"),
    ("grid.delays=[0.015]", "grid.delays"),
    ("env.correction_scale=0.5", "env.correction_scale"),  # without a residual
    ("env.noise_rms=-0.1", "env.noise_rms"),
])
def test_impossible_configs_are_refused_by_name_before_anything_is_built(hydra_compose, override, key):
    cfg = hydra_compose(BASE + [override])
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        ye.validate_yielding(cfg)


def test_the_default_config_validates_with_the_benchmark_layout(hydra_compose):
    cfg = hydra_compose(BASE + ["residual=sample_lqg", "env.correction_scale=0.1"])
    building, config, _, _, specs = ye.validate_yielding(cfg)
    assert building.name == "ohtori_20story" and config.residual and config.correction_scale == 0.1
    assert config.accelerometer_floors == (3, 7, 11, 15, 19) and config.n_devices == 25
    assert [spec.label for spec, _ in specs] == list(cfg.env.records)
    assert sum(len(i) for _, i in specs) == 10  # the benchmark's ten cases


def test_the_ten_cases_are_the_benchmarks_grounds(hydra_compose):
    """The face's ground histories (env windows of the padded, scaled records) against
    ``case_ground`` (the record resampled by nonlinear_frame.resample), case by case: equal, but for
    the one record step after the record's end, where the padded record ramps from its last sample
    to the first zero and ``resample`` drops to zero at once."""
    folder = require_ohtori("elcentro.mat", "hachinhe.mat", "northrdg.mat", "kobe.mat")
    from jaxrl_delay.baselines import nonlinear_sample as ns
    from jaxrl_delay.physics.benchmark_model import BENCHMARK_CASES, read_benchmark_record

    cfg = hydra_compose(BASE)
    _, config, _, _, specs = ye.validate_yielding(cfg)
    columns = bench.load_columns(None, specs)
    exp = type("Exp", (), {"held_out": columns, "env_config": config})()
    grounds = ye._grounds(exp)
    for column, ground in zip(columns, grounds):
        case = next(c for c in BENCHMARK_CASES if f"benchmark {c.record}" == column.record
                    and c.intensity == column.intensity)
        reference = ns.case_ground(case, folder)
        assert ground.shape == reference.shape, column.label
        differ = np.flatnonzero(np.abs(ground - reference) > 1e-9 * np.abs(reference).max())
        record = read_benchmark_record(folder / case.file)
        end = (len(record.acceleration) - 1) * record.dt
        t = differ * 0.005
        assert np.all((t > end - 1e-9) & (t < end + record.dt + 1e-9)), column.label
        assert np.abs(ground - reference).max() <= case.intensity * abs(record.acceleration[-1]) + 1e-12


@pytest.mark.slow
def test_a_short_run_scores_every_policy_on_the_yielding_criteria(hydra_compose, tmp_path):
    folder = require_ohtori("elcentro.mat")
    from conftest import run_in_folder

    from jaxrl_delay.baselines import nonlinear_sample as ns
    from jaxrl_delay.physics.benchmark_model import BENCHMARK_CASES

    cfg = hydra_compose(BASE + ["+learner_part=sac_sample_residual_safe", "train.slots=2",
                                "env.records=[benchmark El Centro]", "env.intensities=[[1.5]]",
                                "abstain.validation_motions=1", "abstain.margins=[0.1]",
                                "abstain.validation_intensities=[1.0]", "agent.hidden=[16,16]"])
    results = run_in_folder(cfg, tmp_path)
    criteria = results["criteria"]
    assert (tmp_path / "run" / "config_resolved.yaml").is_file()
    sample = criteria["baselines"]["sample_lqg"]
    assert set(sample) == {"0.0", "0.02"}
    # The sample row is evaluate_ten_cases' (float64, noise seed EVAL_SEED, 16-bit converters); the
    # grounds differ only in the record step after its end (test_the_ten_cases_are_the_benchmarks_grounds),
    # which moves the free vibration after 50 s, so the normed criteria (J4-J6, J10) by about 1e-5.
    case = next(c for c in BENCHMARK_CASES if c.record == "El Centro" and c.intensity == 1.5)
    import jax

    with jax.enable_x64(True):
        reference = ns.evaluate_ten_cases(folder, cases=[case], seed=bench.EVAL_SEED)[0].criteria
    for name, value in reference.items():
        assert sample["0.0"][0][name] == pytest.approx(value, rel=1e-4, abs=1e-12), name
    assert reference["J9"] > 0  # El Centro x1.5 yields the uncontrolled frame
    for block in ("final", "calibrated"):
        for row in criteria[block]:
            assert {f"J{i}" for i in range(1, 18)} <= set(row[0])
            assert all(math.isfinite(row[0][f"J{i}"]) for i in (1, 2, 7, 10))
    # An abstaining run that never corrects is the sample controller's row at its delay.
    for i, run in enumerate(results["runs"]):
        if criteria["acting_fraction"]["calibrated"][i][0] == 0:
            assert criteria["calibrated"][i][0] == sample[str(run["delay"])][0]
    # The uncontrolled row is 1 on the response criteria.
    assert criteria["uncontrolled"][0]["J1"] == 1.0 and criteria["uncontrolled"][0]["J7"] == 1.0
    assert dataclasses.is_dataclass(cfg)
