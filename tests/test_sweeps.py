"""The ready sweeps: every swept value is a valid config, and a sweep's jobs are collected into one table."""

import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.utils import instantiate
from omegaconf import OmegaConf
from test_study import fake_results
from test_study_configs import STUDIES

from jaxrl_delay.analysis.sweep_table import SweepTable, collect
from jaxrl_delay.run import families
from jaxrl_delay.run.config import check_known_keys, register

ROOT = Path(__file__).resolve().parents[1]
# The sweeps; the studies (sweeps/<study>.yaml, one job per file of sweeps/<study>_part/) are tested in
# test_study_configs.py.
SWEEPS = sorted(p.stem for p in (ROOT / "sweeps").glob("*.yaml") if p.stem not in STUDIES)


def compose_sweep(name: str, overrides=(), hydra_node=True):
    register()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(ROOT / "sweeps"), version_base="1.3"):
        return compose(config_name=name, overrides=[f"hydra.searchpath=[file://{ROOT / 'conf'}]", *overrides],
                       return_hydra_config=hydra_node)


def _split_values(text: str) -> list[str]:
    """Hydra's comma-separated sweep values, keeping the commas inside brackets."""
    out, depth, cur = [], 0, ""
    for ch in str(text):
        depth += ch == "["
        depth -= ch == "]"
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    return [*out, cur]


@pytest.mark.parametrize("name", SWEEPS)
def test_every_swept_value_composes_and_validates(name):
    cfg = compose_sweep(name)
    params = cfg.hydra.sweeper.params
    assert params, f"sweeps/{name}.yaml sweeps nothing"
    # A sweep that collects its jobs into one table (not every sweep does: the classic-control ones
    # render their own report) pairs them against a reference that is one of its values.
    table = cfg.hydra.callbacks.get("sweep_table")
    reference = table.reference if table is not None else None
    if table is not None:
        assert isinstance(instantiate(table), SweepTable)
    for key, values in params.items():
        for value in _split_values(values):
            job = compose_sweep(name, [f"{key}={value}"], hydra_node=False)
            check_known_keys(job)
            typed = OmegaConf.to_object(job)
            families.family_of(typed).validate(typed)
    if reference:
        for item in reference.split(";"):
            key, value = item.split("=", 1)
            assert key in params and value in _split_values(params[key]), (name, item)


def make_job(sweep: Path, overrides: list[str], per_seed: dict, finished=True):
    job = sweep / ",".join(overrides)
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text(OmegaConf.to_yaml(overrides))
    if finished:
        (job / "results.json").write_text(json.dumps(fake_results(per_seed, sorted(next(iter(per_seed.values()))))))


def test_sweep_table_pairs_each_job_against_the_reference(tmp_path):
    seeds = range(5)
    make_job(tmp_path, ["agent.target_period_slots=50", "grid.seeds=[0,1,2,3,4]"],
             {("one_step", 0.0): {s: 0.030 for s in seeds}})
    make_job(tmp_path, ["agent.target_period_slots=1", "grid.seeds=[0,1,2,3,4]"],
             {("one_step", 0.0): {s: 0.010 for s in seeds}})
    make_job(tmp_path, ["agent.target_period_slots=7", "grid.seeds=[0,1,2,3,4]"], {}, finished=False)
    text = collect(tmp_path, reference="agent.target_period_slots=1").read_text()
    assert "2 of 3 jobs finished" in text
    assert "reference job `agent.target_period_slots=1`" in text
    (row,) = [ln for ln in text.splitlines() if ln.startswith("| agent.target_period_slots=50 |")]
    # 0.030 against 0.010 of an uncontrolled 0.04: 25 % against 75 %, on every seed.
    assert "| 25.0 |" in row and "| -50.0 |" in row and "| 0.062 |" in row
    assert "Not finished (no results.json): `agent.target_period_slots=7`" in text
    assert (tmp_path / "sweep.csv").read_text().count("\n") == 3


def test_sweep_table_refuses_a_sweep_with_no_finished_job(tmp_path):
    make_job(tmp_path, ["target.scaling=none"], {}, finished=False)
    with pytest.raises(FileNotFoundError, match="no job folder holds results.json"):
        collect(tmp_path)
