"""The study configs (``sweeps/study.yaml``, ``sweeps/delay_curve.yaml``, ``sweeps/safe_learner.yaml``):
each is one multirun over its config group of jobs (``sweeps/<study>_part/``), and every job composes
exactly the config its study's job list composed before the studies became Hydra configs, lands in the
folder its report reads, and is scored on the held-out records its archived run in ``docs/results/``
used. Composing only: nothing is trained."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.utils import instantiate
from omegaconf import OmegaConf

from jaxrl_delay.analysis import delay_curve, safe_learner, study
from jaxrl_delay.run.config import check_known_keys, records_dir, register, validate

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


# The job lists the analysis modules ran before (study.parts(seeds=10, episodes=400, curve_seeds=5),
# delay_curve.JOBS and safe_learner.JOBS with their default seeds and episodes), each with the name the
# job was run under (python -m jaxrl_delay <overrides> name=<job>). The study's delay-curve and
# safe-learner parts are those studies' own jobs (docs/results/study links to their folders): their
# names are the jobs' names there.
S10, S5, E = "grid.seeds=[0,1,2,3,4,5,6,7,8,9]", "grid.seeds=[0,1,2,3,4]", "train.episodes=400"
BESIDE_LUCERNE = "eval.records=[" + ",".join(f"{records_dir()}/{n}" for n in (
    "RSN879_LANDERS_LCN345.AT2", "RSN6_IMPVALL.I_I-ELC180.AT2", "elCentro.AT2")) + "]"
BOTH = ["experiment=paper_matched", S10, E, "grid.delays=[0.0,5.0]", "agent.methods=[one_step,filtered]",
        "eval.lqr=false"]
FILTERED = ["experiment=paper_matched", S10, E, "grid.delays=[0.0,5.0]", "agent.methods=[filtered]", "eval.lqr=false"]
EXPECTED = {
    ("study", "methods"): ["experiment=paper_matched", S10, E, "agent.methods=[one_step,n_step,delay_shifted,filtered]",
                           BESIDE_LUCERNE],
    ("study", "paper_structure"): ["experiment=paper", S10, E, "grid.delays=[0.0]",
                                   "agent.methods=[one_step,filtered]"],
    ("study", "synthetic_training"): ["experiment=generalisation", S10, E, "grid.delays=[0.0,5.0]",
                                      "agent.methods=[one_step,filtered]"],
    ("study", "delay_aware"): ["experiment=paper_matched", S10, E, "agent=delay_aware", "grid.delays=[5.0]",
                               BESIDE_LUCERNE, "eval.lqr=false"],
    ("study", "delay_predicted"): ["experiment=paper_matched", S10, E, "agent=delay_predicted",
                                   "grid.delays=[5.0,10.0]", BESIDE_LUCERNE, "eval.lqr=false"],
    ("study", "ablation_sync20"): [*BOTH, "agent.target_period_episodes=20"],
    ("study", "ablation_penalty_per_N"): [*BOTH, "env.force_unit=N"],
    ("study", "ablation_no_penalty"): [*BOTH, "env.force_penalty=0.0"],
    ("study", "ablation_unscaled"): [*FILTERED, "target.scaling=none"],
    ("study", "ablation_p05"): [*FILTERED, "target.filter_threshold=0.05"],
    ("study", "ablation_p30"): [*FILTERED, "target.filter_threshold=0.30"],
    ("study", "ablation_geometric_bootstrap"): [*FILTERED, "target.filter_bootstrap=geometric"],
    ("delay_curve", "in_sample"): ["experiment=delay_curve", S5, E],
    ("delay_curve", "in_sample_predicted"): ["experiment=delay_curve", "agent=delay_predicted", S5, E],
    ("delay_curve", "held_out"): ["experiment=delay_curve_held_out", S5, E],
    ("delay_curve", "held_out_predicted"): ["experiment=delay_curve_held_out", "agent=delay_predicted", S5, E],
    ("safe_learner", "held_out"): ["experiment=delay_curve_held_out", "agent=safe",
                                   "agent.methods=[one_step,delay_shifted]", S10, E],
    ("safe_learner", "in_sample_0s"): ["experiment=delay_curve", "agent=safe", "grid.delays=[0.0]", S10, E],
}
JOBS = sorted(EXPECTED)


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
    assert set(study_jobs()) == set(EXPECTED)
    for s in STUDIES:
        assert sorted(swept_jobs(s)) == sorted(j for st, j in study_jobs() if st == s), s
    # The analysis modules read the same jobs.
    assert tuple(swept_jobs("delay_curve")) == delay_curve.JOBS
    assert tuple(swept_jobs("safe_learner")) == safe_learner.JOBS
    assert {(p["sweep"], p["job"]) for p in study.PARTS.values()} == set(EXPECTED)
    assert swept_jobs("study") == [p["job"] for p in study.PARTS.values() if p["sweep"] == "study"]


@pytest.mark.parametrize("study_name, job", JOBS)
def test_each_job_composes_the_config_its_job_list_composed(study_name, job):
    new = OmegaConf.to_container(compose_job(study_name, job), resolve=True)
    old = OmegaConf.to_container(compose_in(ROOT / "conf", "config", [*EXPECTED[study_name, job], f"name={job}"]),
                                 resolve=True)
    assert new == old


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
