"""The delay curve's report: every number is read from the jobs' results files."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from jaxrl_delay.analysis import curves, delay_curve

DELAYS = [0.0, 0.1, 1.0, 10.0]
UNC = 0.04  # m


def fake_results(protocol: str, improvements: dict, seeds=(0, 1, 2), tuned_key: str = "lqr_tuned") -> dict:
    """results.json of a curve job whose final improvement of (method, delay) is improvements[m][i] + seed
    (``tuned_key``: the tuned LQR's key, ``causal`` in a folder written before its rename)."""
    runs = [{"index": i, "method": m, "delay_s": d, "seed": s}
            for i, (m, d, s) in enumerate((m, d, s) for m in improvements for d in DELAYS for s in seeds)]
    final = [UNC * (1 - (improvements[r["method"]][DELAYS.index(r["delay_s"])] + r["seed"]) / 100) for r in runs]
    block = {"uncontrolled": {"peak_displacement": UNC}, "final": {"peak_displacement": final}}
    bounds = {str(d): {"uncontrolled_peak_displacement": UNC, "clairvoyant": {"peak_displacement": UNC * (0.1 + d / 20)},
                       tuned_key: {"peak_displacement": UNC * (0.2 + d / 11)}} for d in DELAYS}
    if protocol == "in_sample":
        evaluations = {"Lucerne": {**block, "protocol": "in_sample", "best": block["final"], "chance": block["final"],
                                   "bounds": bounds}}
    else:
        held = {**block, "protocol": "held_out", "bounds": bounds}
        evaluations = {"synthetic": {**block, "protocol": "training_reference", "bounds": bounds},
                       "A": held, "B": {**held, "final": {"peak_displacement": [UNC * 2] * len(runs)}}}
    return {"runs": runs, "evaluations": evaluations, "episodes": 5, "agent": "paper", "observe": "paper",
            "timings": {"total_s": 60.0, "env_steps_per_s": 1e5}}


def test_delay_marks():
    assert curves.delay_marks(DELAYS, [80, 50, 30, -5]) == (0.1, 10.0)
    assert curves.delay_marks(DELAYS, [80, 20, 60, 10]) == (0.0, None)  # the first drop ends the run
    assert curves.delay_marks(DELAYS, [-3, -5, -1, -2]) == (None, 0.0)


def test_curve_report_reads_every_number_from_the_runs(tmp_path):
    jobs = {"in_sample": fake_results("in_sample", {"one_step": [90, 60, 10, -40]}),
            "held_out": fake_results("held_out", {"one_step": [70, 20, -10, -30], "filtered": [30, 20, 16, 1]})}
    for name, results in jobs.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.json").write_text(json.dumps(results))
    md = delay_curve.write_curve(tmp_path).read_text()
    assert (tmp_path / "delay_curve.png").stat().st_size > 0
    rows = {tuple(c.strip() for c in line.strip("|").split("|")[:2]): [c.strip() for c in line.strip("|").split("|")]
            for line in md.splitlines() if line.startswith("| held") or line.startswith("| in-")}
    # Held out: record A gives the table's number + seed; record B always -100 %; mean over records, then seeds.
    held_zero = np.mean([(70 + s - 100) / 2 for s in (0, 1, 2)])
    assert rows[("held-out", "one-step DQN")][2:] == [f"{held_zero:.1f}", "—", "0"]
    assert rows[("held-out", "filtered DQN")][2:] == [f"{np.mean([(30 + s - 100) / 2 for s in (0, 1, 2)]):.1f}", "—", "0"]
    assert rows[("in-sample", "one-step DQN")][2:] == ["91.0", "0.1", "10"]
    table = list(csv.DictReader(open(tmp_path / "delay_curve.csv")))
    clair = [r for r in table if r["column"] == "clairvoyant" and r["protocol"] == "in_sample"]
    assert [float(r["mean"]) for r in clair] == pytest.approx([100 * (1 - (0.1 + d / 20)) for d in DELAYS], rel=1e-3)
    finals = [r for r in table if r["column"] == "final" and r["protocol"] == "in_sample"]
    assert [float(r["mean"]) for r in finals] == pytest.approx([91, 61, 11, -39], rel=1e-3)
    tuned = [r for r in table if r["column"] == "held_out_lqr_tuned"]
    assert [float(r["mean"]) for r in tuned] == pytest.approx([100 * (1 - (0.2 + d / 11)) for d in DELAYS], rel=1e-3)
    assert "tuned LQR" in md and "causal bound" not in md


def test_a_run_folder_written_under_the_old_names_reads_under_the_new_ones(tmp_path):
    """results.json's old key ``causal`` and results.csv's old row ``causal`` read as ``lqr_tuned``."""
    from jaxrl_delay.analysis import frame
    from jaxrl_delay.run import results_table

    results = fake_results("held_out", {"one_step": [70, 20, -10, -30]}, tuned_key="causal")
    (tmp_path / "held_out").mkdir()
    (tmp_path / "held_out" / "results.json").write_text(json.dumps(results))
    loaded = results_table.load_results(tmp_path / "held_out")
    assert "lqr_tuned" in loaded["evaluations"]["A"]["bounds"]["0.0"] and "causal" not in json.dumps(loaded)
    assert loaded == results_table.upgrade(results) and results_table.upgrade(loaded) == loaded
    assert loaded["evaluations"]["A"]["bounds"]["0.0"]["lqr_tuned"] == results["evaluations"]["A"]["bounds"]["0.0"]["causal"]
    table = results_table.csv_text(results_table.rows({**loaded, "agent": "paper", "observe": "paper"}))
    (tmp_path / "old.csv").write_text(table.replace(",lqr_tuned,", ",causal,"))
    methods = set(results_table.read(tmp_path / "old.csv")["method"])
    assert "lqr_tuned" in methods and "causal" not in methods
    (tmp_path / "held_out" / "results.csv").write_text(table.replace(",lqr_tuned,", ",causal,"))
    read = frame.load({"held_out": tmp_path / "held_out"})  # the one loader reads the old row under its new name
    assert set(read[read.learner == ""].method) == {"uncontrolled", "lqr_tuned", "clairvoyant"}


def test_the_report_is_rendered_from_run_folders_only(tmp_path):
    """The command line and the study configs' Hydra callback render the folders they are given;
    the report's command runs the study's multirun (sweeps/delay_curve.yaml) and then renders."""
    from omegaconf import OmegaConf

    (tmp_path / "in_sample").mkdir()
    results = fake_results("in_sample", {"one_step": [90, 60, 10, -40]})
    (tmp_path / "in_sample" / "results.json").write_text(json.dumps(results))
    delay_curve.main([str(tmp_path)])
    md = (tmp_path / "delay_curve.md").read_text()
    assert f"`python -m jaxrl_delay -m --config-name delay_curve hydra.sweep.dir={tmp_path}; " in md
    assert f"python -m jaxrl_delay.analysis.delay_curve {tmp_path}` (finished jobs are read, not rerun)" in md
    (tmp_path / "delay_curve.md").unlink()
    delay_curve.Report().on_multirun_end(OmegaConf.create({"hydra": {"sweep": {"dir": str(tmp_path)}}}))
    assert (tmp_path / "delay_curve.md").read_text() == md
