"""The study configs (``sweeps/study.yaml``, ``sweeps/delay_curve.yaml``, ``sweeps/safe_learner.yaml``):
each is one multirun over its config group of jobs (``sweeps/<study>_part/``), the reports read the same
jobs, and every job is valid, lands in the folder its report reads, and is scored on the held-out records
its archived run in ``docs/results/`` used. Composing only: nothing is trained."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.utils import instantiate
from omegaconf import OmegaConf

from jaxrl_delay.analysis import cli, study
from jaxrl_delay.run.config import check_known_keys, register, validate

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ROOT / "sweeps"
# sweeps/<study>.yaml sweeps +<study>_part over the files of sweeps/<study>_part/ (one job each).
STUDIES = ("study", "delay_curve", "safe_learner")


def group(study_name: str) -> str:
    return f"{study_name}_part"


@functools.cache
def study_jobs() -> dict[tuple[str, str], Path]:
    """``{(study, job): its part file}`` for every file of every study's group in sweeps/."""
    return {(s, path.stem): path for s in STUDIES for path in sorted((SWEEPS / group(s)).glob("*.yaml"))}


JOBS = sorted(study_jobs())


def compose_in(config_dir: Path, name: str, overrides, hydra_node=False):
    register()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir), version_base="1.3"):
        extra = [f"hydra.searchpath=[file://{ROOT / 'conf'}]"] if config_dir == SWEEPS else []
        return compose(config_name=name, overrides=[*extra, *overrides], return_hydra_config=hydra_node)


@functools.cache
def swept_jobs(study_name: str) -> list[str]:
    """The jobs ``sweeps/<study>.yaml`` sweeps, in order (its one sweeper param, +<study>_part)."""
    params = compose_in(SWEEPS, study_name, [], hydra_node=True).hydra.sweeper.params
    assert list(params) == [f"+{group(study_name)}"]
    return params[f"+{group(study_name)}"].split(",")


def job_override(study_name: str, job: str) -> str:
    """The override Hydra's basic sweeper gives the job (``+<study>_part=<job>``)."""
    return f"+{group(study_name)}={job}"


@functools.cache
def compose_job(study_name: str, job: str):
    """The config of the job ``python -m jaxrl_delay -m --config-name <study>`` runs as
    ``<job>``."""
    return compose_in(SWEEPS, study_name, [job_override(study_name, job)])


def test_every_study_job_is_a_part_file_and_every_part_file_a_swept_job():
    for s in STUDIES:
        assert sorted(swept_jobs(s)) == sorted(j for st, j in study_jobs() if st == s), s
    # The reports read their jobs from the sweeps, in the order the multirun runs them.
    for s in STUDIES:
        assert cli.jobs(s) == swept_jobs(s)
    assert {(p["sweep"], p["job"]) for p in study.PARTS.values()} == set(study_jobs())
    assert swept_jobs("study") == [p["job"] for p in study.PARTS.values() if p["sweep"] == "study"]


@pytest.mark.parametrize("study_name, job", JOBS)
def test_each_job_is_valid_and_lands_where_its_report_reads(study_name, job):
    cfg = compose_in(SWEEPS, study_name, [job_override(study_name, job)], hydra_node=True)
    assert cfg.hydra.sweep.dir == f"multirun/{study_name}"
    assert OmegaConf.select(cfg, "hydra.sweep.subdir") == job  # the job's folder: its name
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher") and cfg.hydra.launcher.n_jobs == 1
    callback = instantiate(cfg.hydra.callbacks.report)
    assert callback.render.__module__ == f"jaxrl_delay.analysis.{study_name}"
    job_cfg = compose_job(study_name, job)
    check_known_keys(job_cfg)
    validate(OmegaConf.to_object(job_cfg))


@pytest.mark.parametrize("study_name", STUDIES)
def test_the_cluster_launcher_replaces_joblib(study_name):
    cfg = compose_in(SWEEPS, study_name, [job_override(study_name, swept_jobs(study_name)[0]),
                                          "hydra/launcher=submitit_slurm", "hydra.launcher.partition=p"],
                     hydra_node=True)
    assert cfg.hydra.launcher._target_.endswith("SlurmLauncher") and cfg.hydra.launcher.partition == "p"


@pytest.mark.parametrize("study_name, job", JOBS)
def test_the_report_shows_the_overrides_the_job_stands_for(study_name, job):
    """The report's 'Overrides:' line of a job run as +<study>_part=<job> (read from its part file):
    composing the main config with them gives the job's config."""
    (name,) = [n for n, p in study.PARTS.items() if (p["sweep"], p["job"]) == (study_name, job)]
    shown = study.expanded_overrides([job_override(study_name, job)])
    assert f"name={job}" not in shown and not any(o.startswith(f"+{group(study_name)}") for o in shown)
    again = OmegaConf.to_container(compose_in(ROOT / "conf", "config", [*shown, f"name={job}"]), resolve=True)
    assert again == OmegaConf.to_container(compose_job(study_name, job), resolve=True), name


# The archived runs in docs/results/ of each job: study parts in docs/results/study/<part>, the others in
# docs/results/<study>/<job>.
def docs_folder(study_name: str, job: str) -> Path:
    return ROOT / "docs" / "results" / study_name / job


@pytest.mark.parametrize("study_name, job", JOBS)
def test_held_out_records_are_those_the_archived_run_used(study_name, job):
    resolved = docs_folder(study_name, job) / "config_resolved.yaml"
    if not resolved.exists():
        pytest.skip(f"no archived run of {study_name} {job}")
    used = [Path(r).name for r in OmegaConf.load(resolved).eval.records]
    job_cfg = OmegaConf.to_container(compose_job(study_name, job), resolve=True)
    composed = [Path(r).name for r in job_cfg["eval"]["records"]]
    assert composed == used
    assert OmegaConf.load(resolved).name == job


def test_held_out_records_are_named_once():
    """The record lists live in conf/held_out/ only: no experiment or study config spells a record."""
    lists = {p.stem: OmegaConf.load(p).records for p in (ROOT / "conf" / "held_out").glob("*.yaml")}
    assert set(lists) == {"trained_on_synthetic", "trained_on_lucerne260"}
    files = [*(ROOT / "conf" / "experiment").glob("*.yaml"), *SWEEPS.rglob("*.yaml")]
    assert not [p.name for p in files if ".AT2" in p.read_text()]
    for experiment in ("generalisation", "delay_curve_held_out"):
        cfg = OmegaConf.to_container(compose_in(ROOT / "conf", "config", [f"experiment={experiment}"]), resolve=True)
        assert [Path(r).name for r in cfg["eval"]["records"]] == [Path(r).name for r in lists["trained_on_synthetic"]]
