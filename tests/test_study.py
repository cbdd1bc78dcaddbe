"""The study: its parts are valid jobs (of sweeps/study.yaml, and of the delay curve's and the safe
learner's multiruns), and its report, read from finished run folders only, pairs runs by seed across jobs."""

import json

import numpy as np
import pytest
import scipy.stats
from omegaconf import OmegaConf
from test_study_configs import compose_job

from jaxrl_delay.analysis import frame as F
from jaxrl_delay.analysis import paired, study
from jaxrl_delay.run.config import check_known_keys, methods_of

METRICS = ("peak_displacement", "peak_velocity", "peak_relative_acceleration")


@pytest.fixture(scope="module")
def composed_parts(tmp_path_factory):
    """Each part's description (no run folder: its overrides are its part file's) and the config
    of its job."""
    spec = study.resolved_parts(tmp_path_factory.mktemp("no_runs") / "study", study.PARTS)
    return spec, {name: compose_job(part["sweep"], part["job"]) for name, part in spec.items()}


def test_every_part_is_a_valid_config_with_the_study_size(composed_parts):
    spec, cfgs = composed_parts
    for name, cfg in cfgs.items():
        check_known_keys(cfg)
        obj = OmegaConf.to_object(cfg)
        # The delay curve's parts keep its own protocol (5 seeds); every other part has the study's 10.
        assert list(obj.grid.seeds) == list(range(5 if spec[name]["sweep"] == "delay_curve" else 10)), name
        assert obj.train.slots == 400, name
    assert {0.0, 5.0, 10.0} <= set(cfgs["methods"].grid.delays)
    assert cfgs["paper_structure"].structure.preset == "paper"
    assert list(cfgs["paper_structure"].grid.delays) == [0.0]


def test_parts_run_what_their_description_says(composed_parts):
    spec, cfgs = composed_parts
    objs = {name: OmegaConf.to_object(cfg) for name, cfg in cfgs.items()}

    def methods(name):
        return methods_of(objs[name])

    assert methods("delay_aware") == ["one_step"] and objs["delay_aware"].observe == "pending"
    assert methods("delay_predicted") == ["one_step"] and objs["delay_predicted"].observe == "predicted"
    assert set(methods("methods")) == {"one_step", "n_step", "delay_shifted", "filtered"}
    for name in ("ablation_unscaled", "ablation_p05", "ablation_p30", "ablation_geometric_bootstrap"):
        assert methods(name) == ["filtered"], name
    # The slow-sync ablation keeps the paper's number of syncs (20 over the run), not its period; the
    # report states the number its config gives.
    for name, syncs in (("ablation_sync20", 20), ("ablation_p05", 400)):
        slots = cfgs[name].train.slots
        assert slots // cfgs[name].agent.target_period_slots == syncs, name
        assert f"({syncs} target syncs over {slots} episodes)" in spec[name]["about"], name
    # Another multirun's part says how many seeds its config runs.
    for name in ("safe_held_out", "safe_in_sample_0s"):
        assert spec[name]["about"].endswith(f", {len(cfgs[name].grid.seeds)} seeds"), name
    # The delay curve is a part of the study: its four jobs, 11 delays each.
    curve = [n for n in spec if n.startswith("delay_curve_")]
    assert len(curve) == 4 and all(len(cfgs[n].grid.delays) == 11 for n in curve)
    assert methods("delay_curve_in_sample") == ["one_step", "delay_shifted", "filtered"]
    assert objs["delay_curve_held_out_predicted"].observe == "predicted"
    # The safe learner: held out along the curve, and in-sample at 0 s, with its abstention margins.
    assert objs["safe_held_out"].observe == "predicted" and len(cfgs["safe_held_out"].grid.delays) == 11
    assert methods("safe_held_out") == ["one_step", "delay_shifted"] and methods("safe_in_sample_0s") == ["one_step"]
    assert len(objs["safe_held_out"].abstain.margins) > 1 and len(objs["safe_held_out"].eval.records) == 3
    assert list(cfgs["safe_in_sample_0s"].grid.delays) == [0.0]
    assert cfgs["ablation_p05"].target.filter_threshold == pytest.approx(0.05)
    assert len(objs["synthetic_training"].eval.records) == 3  # scored on the held-out records


def fake_results(per_seed: dict, order: list[int], record="rec", protocol="in_sample", uncontrolled=0.04):
    """results.json as the runner writes it, for runs given as {(method, delay): {seed: peak_displacement}}."""
    runs, final = [], {m: [] for m in METRICS}
    for (method, delay), values in per_seed.items():
        for seed in order:
            runs.append({"method": method, "delay_s": delay, "seed": seed})
            for m in METRICS:
                final[m].append(values[seed])
    block = {"protocol": protocol, "final": final, "uncontrolled": dict.fromkeys(METRICS, uncontrolled)}
    return {"name": "fake", "structure": "s", "motion": "m", "acceleration": "relative", "episodes": 7,
            "agent": "paper", "observe": "paper",
            "n_seeds": len(order), "runs": runs, "evaluations": {record: block}, "timings": {"total_s": 60.0}}


def as_table(results: dict, tmp_path, name: str):
    """A job's long table, read by the one loader from a run folder holding ``results``."""
    (tmp_path / name).mkdir()
    (tmp_path / name / "results.json").write_text(json.dumps(results))
    return F.load({name: tmp_path / name})


def test_paired_across_pairs_by_seed_not_by_position(tmp_path):
    rng = np.random.default_rng(0)
    base = {s: 0.02 + 0.01 * rng.random() for s in range(8)}
    ablated = {s: base[s] * (0.8 + 0.05 * rng.random()) for s in range(8)}
    reference = fake_results({("filtered", 0.0): base}, order=list(range(8)))
    # Same seeds, listed in another order, and one seed the reference never ran.
    ablated[9] = 0.001
    results = fake_results({("filtered", 0.0): ablated}, order=[9, 3, 1, 7, 0, 5, 2, 6, 4])
    (row,) = paired.paired_across(as_table(results, tmp_path, "a"), as_table(reference, tmp_path, "b"), "ablated",
                                  "default")
    seeds = range(8)
    diff = [100 * (1 - ablated[s] / 0.04) - 100 * (1 - base[s] / 0.04) for s in seeds]
    assert row["n"] == 8
    assert row["mean_difference"] == pytest.approx(np.mean(diff))
    assert row["p_wilcoxon"] == pytest.approx(scipy.stats.wilcoxon(diff).pvalue)
    assert row["direction"] == "a > b" and row["significant"]
    assert row["method"] == "filtered (ablated)" and row["baseline"] == "filtered (default)"


def test_paired_across_compares_with_a_named_reference_method(tmp_path):
    reference = fake_results({("one_step", 5.0): {0: 0.05, 1: 0.06, 2: 0.07},
                              ("filtered", 5.0): {0: 0.01, 1: 0.01, 2: 0.01}}, order=[0, 1, 2])
    results = fake_results({("one_step", 5.0): {0: 0.04, 1: 0.05, 2: 0.06}}, order=[0, 1, 2])
    (row,) = paired.paired_across(as_table(results, tmp_path, "a"), as_table(reference, tmp_path, "b"), "delay-aware",
                                  "methods", reference_method="one_step")
    assert row["mean_difference"] == pytest.approx(100 * 0.01 / 0.04)


def test_study_report_collects_finished_parts_and_names_missing_ones(tmp_path):
    seeds = [0, 1, 2, 3]
    default = {("one_step", 0.0): {s: 0.010 + 0.001 * s for s in seeds},
               ("filtered", 0.0): {s: 0.020 + 0.001 * s for s in seeds}}
    ablated = {("filtered", 0.0): {s: 0.015 + 0.001 * s for s in seeds}}
    for name, per_seed in (("methods", default), ("ablation_p05", ablated)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.json").write_text(json.dumps(fake_results(per_seed, seeds)))
    text = study.write_study(tmp_path).read_text()
    assert "Measured wall time of all parts: 2.0 min" in text
    # The ablation row: filtered with p = 5 % against the default filtered run, +12.5 pp on every seed.
    (line,) = [ln for ln in text.splitlines() if ln.startswith("| p05 |") and "filter threshold p = 5 %" in ln]
    assert "+12.5 [12.5, 12.5]" in line and "| 0.125 |" in line
    # Which method wins: the ablation's filtered runs against the default one-step runs, -12.5 pp.
    (line,) = [ln for ln in text.split("## Which method wins")[1].splitlines() if ln.startswith("| p05 |")]
    assert "| -12.5 [-12.5, -12.5] | 0.125 |" in line
    assert "not run yet (no results.json)" in text.split("### delay_aware")[1].split("###")[0]
    assert "| filtered DQN |" in text


def test_the_report_reads_the_parts_where_the_study_configs_write_them(tmp_path):
    """multirun/study/<part> for the study's own parts, multirun/delay_curve/<job> and
    multirun/safe_learner/<job> for the others; the overrides shown are those the job was launched
    with (Hydra's .hydra/overrides.yaml), its part (+study_part=<part>) as the overrides its part file
    stands for, the held-out record list as the records the run used."""
    seeds = [0, 1, 2]
    runs = {("one_step", 5.0): {s: 0.01 for s in seeds}}
    out = tmp_path / "multirun" / "study"
    for folder in (out / "methods", out / "delay_aware", tmp_path / "multirun" / "delay_curve" / "in_sample"):
        (folder / ".hydra").mkdir(parents=True)
        (folder / "results.json").write_text(json.dumps(fake_results(runs, seeds)))
    (out / "methods" / ".hydra" / "overrides.yaml").write_text(OmegaConf.to_yaml(
        ["experiment=paper_matched", "train.episodes=50", "+held_out=trained_on_lucerne260", "name=methods"]))
    (out / "methods" / "config_resolved.yaml").write_text("eval:\n  records: [/r/A.AT2, /r/B.AT2]\n")
    # A job of `python -m jaxrl_delay -m --config-name study grid.delays=[10.0]`.
    (out / "delay_aware" / ".hydra" / "overrides.yaml").write_text(OmegaConf.to_yaml(
        ["+study_part=delay_aware", "grid.delays=[10.0]"]))
    (out / "delay_aware" / "config_resolved.yaml").write_text("eval:\n  records: [/r/C.AT2]\n")
    (out / "methods" / "fig_responses.png").write_bytes(b"png")
    study.main([str(out)])
    text = (out / "study.md").read_text()
    methods = text.split("### methods")[1].split("###")[0]
    assert "Overrides: `experiment=paper_matched train.episodes=50 eval.records=[/r/A.AT2,/r/B.AT2]`." in methods
    assert "](methods/results.md)" in methods and "](methods/fig_responses.png)" in methods
    aware = text.split("### delay_aware")[1].split("###")[0]
    # Its part file's overrides, the command line's grid.delays in place, the record list as the records used.
    shown = " ".join("eval.records=[/r/C.AT2]" if o.startswith("+held_out=") else o
                     for o in study.expanded_overrides(["+study_part=delay_aware", "grid.delays=[10.0]"]))
    assert f"Overrides: `{shown}`." in aware and "grid.delays=[10.0]" in shown
    assert "grid.seeds=[0,1,2,3,4,5,6,7,8,9]" in shown and "train.slots=400" in shown  # its +study_setup=job
    curve = text.split("### delay_curve_in_sample\n")[1].split("###")[0]
    assert "](../delay_curve/in_sample/results.md)" in curve
    # A part with no run folder is described from its part file (sweeps/study_part/ablation_p05.yaml):
    # its comment and the number of target syncs its config (with its +study_setup) fixes.
    p05 = text.split("### ablation_p05")[1].split("###")[0]
    assert f"_{study.cli.about('study', 'ablation_p05')} (400 target syncs over 400 episodes)_" in p05
    assert "not run yet (no results.json)" in text.split("### ablation_p30")[1].split("###")[0]
    # Nothing is run: the report's command runs the three studies' multiruns, then renders this report.
    for name in ("study", "delay_curve", "safe_learner"):
        assert (f"python -m jaxrl_delay -m --config-name {name} "
                f"hydra.sweep.dir={tmp_path / 'multirun' / name}; ") in text
    assert f"python -m jaxrl_delay.analysis.study {out}` (finished parts are read, not rerun)" in text


def test_the_command_line_renders_only_folders_that_exist(tmp_path, capsys):
    with pytest.raises(SystemExit):
        study.main([str(tmp_path / "missing")])
    assert "not a folder" in capsys.readouterr().err
