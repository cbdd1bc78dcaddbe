"""The continuous delay curve: its sweep's jobs compose the configs they stand for, and its report reads
every number (learners, bounds, goals) from the jobs' results files. Nothing is trained."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from jaxrl_delay.analysis import cli, continuous_curve
from jaxrl_delay.run.config import check_known_keys, validate
from test_study_configs import SWEEPS, compose_in

STUDY = "continuous_curve"
DELAYS = [0.0, 0.01, 0.02, 0.05, 0.1, 1.0]
UNC = 0.04  # m


def line_with(md: str, *phrases: str) -> str:
    """The one line of ``md`` that holds every phrase (a report's wording may change around them)."""
    (line,) = [x for x in md.splitlines() if all(p in x for p in phrases)]
    return line


def compose_job(job: str, hydra_node: bool = False):
    return compose_in(SWEEPS, STUDY, [f"+{STUDY}_part={job}"], hydra_node=hydra_node)


def swept() -> list[str]:
    params = compose_in(SWEEPS, STUDY, [], hydra_node=True).hydra.sweeper.params
    return params[f"+{STUDY}_part"].split(",")


def test_the_sweep_runs_every_part_file_and_the_report_reads_every_job():
    parts = sorted(p.stem for p in (SWEEPS / f"{STUDY}_part").glob("*.yaml"))
    assert sorted(swept()) == parts
    assert swept() == cli.jobs(STUDY)


@pytest.mark.parametrize("job", cli.jobs(STUDY))
def test_each_job_is_its_experiment_and_agent_valid_and_in_its_folder(job):
    new = OmegaConf.to_container(compose_job(job), resolve=True)
    assert new["name"] == job and new["agent"]["learner"] in ("sac", "td3")
    assert new["eval"]["bounds"] == (job in ("held_out_sac", "in_sample_sac"))  # one job per protocol writes them
    assert new["env"]["action"] == "continuous" and new["agent"]["hidden"] == [64, 64]
    assert new["grid"]["delays"] == [0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]
    assert new["grid"]["seeds"] == [0, 1, 2, 3, 4]
    cfg = compose_job(job, hydra_node=True)
    assert cfg.hydra.sweep.dir == f"multirun/{STUDY}" and OmegaConf.select(cfg, "hydra.sweep.subdir") == job
    assert instantiate(cfg.hydra.callbacks.report).render.__module__ == f"jaxrl_delay.analysis.{STUDY}"
    job_cfg = compose_job(job)
    check_known_keys(job_cfg)
    validate(OmegaConf.to_object(job_cfg))


@pytest.mark.parametrize("job, learner", [("held_out_abstaining", "td3"), ("held_out_abstaining_sac", "sac"),
                                          ("held_out_abstaining_sac_residual", "sac")])
def test_the_abstaining_jobs_are_the_predicted_state_learners_with_margins(job, learner):
    cfg = compose_job(job)
    assert cfg.agent.learner == learner and cfg.observe == "predicted"
    assert len(cfg.abstain.margins) > 1 and cfg.abstain.validation_motions >= 1


def fake_results(protocol: str, improvement, column="final", learner="td3", observe="predicted",
                 bounds=True, seeds=(0, 1, 2), residual=False) -> dict:
    """results.json of a job whose ``column`` improvement at DELAYS[i] is improvement[i] + seed on record A
    and improvement[i] - seed on record B (held out: mean over records = improvement[i])."""
    runs = [{"index": i, "method": "one_step", "delay_s": d, "seed": s}
            for i, (d, s) in enumerate((d, s) for d in DELAYS for s in seeds)]

    def block(sign):
        peaks = [UNC * (1 - (improvement[DELAYS.index(r["delay_s"])] + sign * r["seed"]) / 100) for r in runs]
        return {"uncontrolled": {"peak_displacement": UNC}, column: {"peak_displacement": peaks}}

    def bound(d):
        return {"uncontrolled_peak_displacement": UNC, "clairvoyant": {"peak_displacement": UNC * 0.01},
                "lqr_tuned": {"peak_displacement": UNC * (0.10 + d)},  # 90 % at 0 s, 80 % at 0.1 s
                "lqr_tuned_continuous": {"peak_displacement": UNC * (0.09 + d)}}  # 91 % at 0 s

    b = {"bounds": {str(d): bound(d) for d in DELAYS}} if bounds else {}
    if protocol == "in_sample":
        evaluations = {"Lucerne": {**block(1), "protocol": "in_sample", **b}}
    else:
        evaluations = {"synthetic": {**block(1), "protocol": "training_reference", **b},
                       "A": {**block(1), "protocol": "held_out", **b}, "B": {**block(-1), "protocol": "held_out", **b}}
    return {"runs": runs, "evaluations": evaluations, "episodes": 30, "n_seeds": len(seeds), "learner": learner,
            "agent": learner, "residual_base": "lqr_tuned" if residual else None,
            "observe": observe, "acceleration": "relative", "timings": {"total_s": 60.0, "env_steps_per_s": 1e5}}


def write_jobs(folder, jobs: dict) -> None:
    for job, results in jobs.items():
        (folder / job).mkdir()
        (folder / job / "results.json").write_text(json.dumps(results))


def test_goals_tables_and_csv_are_read_from_the_runs(tmp_path):
    write_jobs(tmp_path, {
        "held_out_sac": fake_results("held_out", [95, 50, 40, 30, -20, -300], learner="sac", observe="paper"),
        "held_out_td3_predicted": fake_results("held_out", [89.5, 85, 80, 79, 81, 10], bounds=False),
        "held_out_abstaining": fake_results("held_out", [89, 84, 70, 40, 1, -3], column="calibrated", bounds=False),
        "held_out_abstaining_sac": fake_results("held_out", [90, 80, 70, 60, 1, 0], column="calibrated",
                                                learner="sac", bounds=False),
        "in_sample_sac": fake_results("in_sample", [96, 60, 50, 40, 0, -100], learner="sac", observe="paper"),
    })
    md = continuous_curve.write_report(tmp_path, dqn_dir=tmp_path / "none").read_text()
    # The best learner is the best over 0-0.1 s (predicted-state TD3), not the best at 0 s (SAC).
    assert "is **predicted-state TD3**" in md
    near = line_with(md, "2 pp of the continuous tuned LQR at 0 s")
    assert "yes" in near and "89.5 %" in near and "91.0 %" in near and "(-1.5 pp)" in near
    # The 11-level tuned LQR is 90 - 100 d %: 89 at 0.01 s, 85 at 0.05 s, 80 at 0.1 s.
    short = line_with(md, "11-level tuned LQR at 0–0.1 s")
    assert "0 s: 89.5 vs 90.0 (**no**, [89.5, 89.5]); 0.01 s: 85.0 vs 89.0 (**no**, [85.0, 85.0])" in short
    assert "0.1 s: 81.0 vs 80.0 (yes)" in short
    # Abstaining: mean -3 at 1 s with seeds +-s around it: fails the mean rule at 1 s only.
    assert "**no** at 1 of 6: 1 s (-3.0" in line_with(md, "abstaining predicted-state TD3 (the best learner's)")
    assert "yes, at all 6 delays" in line_with(md, "abstaining predicted-state SAC", "no harm")
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.strip("|").split("|")[1:]]
            for line in md.split("## Held out")[1].split("##")[0].splitlines() if line.startswith("| ")}
    assert rows["SAC"][:2] == ["95.0", "50.0"]
    assert rows["abstaining predicted-state TD3 (calibrated)"][-1] == "-3.0"
    assert rows[continuous_curve.REFERENCES["lqr_tuned_continuous"]][0] == "91.0"
    assert not any("bound" in name for name in rows if "tuned LQR" in name)  # a baseline, not a bound
    table = list(csv.DictReader(open(tmp_path / f"{STUDY}.csv")))
    sac_in = [r for r in table if r["job"] == "in_sample_sac"]
    assert [float(r["mean"]) for r in sac_in] == pytest.approx([97, 61, 51, 41, 1, -99], rel=1e-3)  # + mean seed 1
    assert (tmp_path / f"{STUDY}.png").stat().st_size > 0


def test_the_dqn_curve_is_paired_by_seed_with_the_best_learner(tmp_path):
    dqn = tmp_path / "delay_curve"
    dqn.mkdir()
    write_jobs(dqn, {"held_out_predicted": fake_results("held_out", [80] * len(DELAYS), learner="dqn")})
    cont = tmp_path / STUDY
    cont.mkdir()
    write_jobs(cont, {"held_out_td3_predicted": fake_results("held_out", [85] * len(DELAYS))})
    md = continuous_curve.write_report(cont).read_text()  # the DQN curve beside the folder
    assert "predicted-state one-step DQN (11 levels)" in md
    assert "| 0 | 85.0 | 80.0 | +5.0 |" in md  # the same +5 pp on every seed: a point
    assert np.isclose(continuous_curve._mean({0.0: {0: 1.0, 1: 3.0}}, 0.0), 2.0)


def test_a_residual_best_learner_is_named_beside_the_best_learner_from_scratch(tmp_path):
    """The residual SAC starts from the tuned LQR: where it is the best learner, the goals also give
    the best learner that learns the whole force, and its abstaining version is the residual's."""
    write_jobs(tmp_path, {
        "held_out_sac": fake_results("held_out", [95, 50, 40, 30, -20, -300], learner="sac", observe="paper"),
        "held_out_td3_predicted": fake_results("held_out", [89.5, 85, 80, 79, 81, 10], bounds=False),
        "held_out_sac_residual": fake_results("held_out", [99, 95, 94, 90, 79, 0], learner="sac", bounds=False,
                                              residual=True),
        "held_out_abstaining_sac_residual": fake_results("held_out", [99, 95, 94, 90, 80, -4], column="calibrated",
                                                         learner="sac", bounds=False, residual=True),
    })
    md = continuous_curve.write_report(tmp_path, dqn_dir=tmp_path / "none").read_text()
    label = "residual predicted-state SAC (on the tuned LQR)"
    assert "its zero action is the continuous tuned LQR" in line_with(md, f"is **{label}**")
    # Seeds 0, 1, 2 at +-s on two records: each seed's mean is the curve's value, so the interval is a point.
    assert "0 s: 99.0 vs 90.0 (yes)" in md and "0.1 s: 79.0 vs 80.0 (**no**, [79.0, 79.0])" in md
    scratch = next(x for x in md.splitlines() if x.startswith("- **The best learner from scratch**"))
    assert "predicted-state TD3" in scratch and "0.1 s: 81.0 vs 80.0 (yes)" in scratch
    assert "**no** at 1 of 6: 1 s (-4.0" in line_with(md, f"**abstaining {label} (the best learner's)")
    rows = [r.split("|")[1].strip() for r in md.split("## Held out")[1].split("##")[0].splitlines() if r.startswith("| ")]
    assert label in rows and f"abstaining {label} (calibrated)" in rows
