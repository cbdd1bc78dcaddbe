"""The study configs (``sweeps/study_*.yaml``, ``sweeps/delay_curve_*.yaml``, ``sweeps/safe_learner_*.yaml``):
every job composes exactly the config its study's job list composed before the studies became Hydra
configs, lands in the folder its report reads, and is scored on the held-out records its archived run
in ``docs/`` used. Composing only: nothing is trained."""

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
STUDIES = ("study", "delay_curve", "safe_learner")  # sweeps/_<study>.yaml holds what a study's jobs share


@functools.cache
def study_configs() -> dict[str, str]:
    """``{config: study}`` for every study config in sweeps/ (its first default is the study's base)."""
    out = {}
    for path in sorted(SWEEPS.glob("*.yaml")):
        first = OmegaConf.load(path).get("defaults", [None])[0]
        if isinstance(first, str) and first.startswith("_"):
            out[path.stem] = first.removeprefix("_")
    return out


# The job lists the analysis modules ran before (study.parts(seeds=10, episodes=400, curve_seeds=5),
# delay_curve.JOBS and safe_learner.JOBS with their default seeds and episodes), each with the name the
# job was run under (python -m jaxrl_delay <overrides> name=<job>). The study's delay-curve and
# safe-learner parts are those studies' own jobs (docs/study links to their folders): their names are
# the jobs' names there.
S10, S5, E = "grid.seeds=[0,1,2,3,4,5,6,7,8,9]", "grid.seeds=[0,1,2,3,4]", "train.episodes=400"
BESIDE_LUCERNE = "eval.records=[" + ",".join(f"{records_dir()}/{n}" for n in (
    "RSN879_LANDERS_LCN345.AT2", "RSN6_IMPVALL.I_I-ELC180.AT2", "elCentro.AT2")) + "]"
BOTH = ["experiment=paper_matched", S10, E, "grid.delays=[0.0,5.0]", "agent.methods=[one_step,filtered]",
        "eval.lqr=false"]
FILTERED = ["experiment=paper_matched", S10, E, "grid.delays=[0.0,5.0]", "agent.methods=[filtered]", "eval.lqr=false"]
EXPECTED = {
    "study_methods": ["experiment=paper_matched", S10, E, "agent.methods=[one_step,n_step,delay_shifted,filtered]",
                      BESIDE_LUCERNE],
    "study_paper_structure": ["experiment=paper", S10, E, "grid.delays=[0.0]", "agent.methods=[one_step,filtered]"],
    "study_synthetic_training": ["experiment=generalisation", S10, E, "grid.delays=[0.0,5.0]",
                                 "agent.methods=[one_step,filtered]"],
    "study_delay_aware": ["experiment=paper_matched", S10, E, "agent=delay_aware", "grid.delays=[5.0]", BESIDE_LUCERNE,
                          "eval.lqr=false"],
    "study_delay_predicted": ["experiment=paper_matched", S10, E, "agent=delay_predicted", "grid.delays=[5.0,10.0]",
                              BESIDE_LUCERNE, "eval.lqr=false"],
    "study_ablation_sync20": [*BOTH, "agent.target_period_episodes=20"],
    "study_ablation_penalty_per_N": [*BOTH, "env.force_unit=N"],
    "study_ablation_no_penalty": [*BOTH, "env.force_penalty=0.0"],
    "study_ablation_unscaled": [*FILTERED, "target.scaling=none"],
    "study_ablation_p05": [*FILTERED, "target.filter_threshold=0.05"],
    "study_ablation_p30": [*FILTERED, "target.filter_threshold=0.30"],
    "study_ablation_geometric_bootstrap": [*FILTERED, "target.filter_bootstrap=geometric"],
    "delay_curve_in_sample": ["experiment=delay_curve", S5, E],
    "delay_curve_in_sample_predicted": ["experiment=delay_curve", "agent=delay_predicted", S5, E],
    "delay_curve_held_out": ["experiment=delay_curve_held_out", S5, E],
    "delay_curve_held_out_predicted": ["experiment=delay_curve_held_out", "agent=delay_predicted", S5, E],
    "safe_learner_held_out": ["experiment=delay_curve_held_out", "agent=safe", "agent.methods=[one_step,delay_shifted]",
                              S10, E],
    "safe_learner_in_sample_0s": ["experiment=delay_curve", "agent=safe", "grid.delays=[0.0]", S10, E],
}


def job_name(config: str) -> str:
    return config.removeprefix(study_configs()[config] + "_")


def compose_in(config_dir: Path, name: str, overrides, hydra_node=False):
    register()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir), version_base="1.3"):
        extra = [f"hydra.searchpath=[file://{ROOT / 'conf'}]"] if config_dir == SWEEPS else []
        return compose(config_name=name, overrides=[*extra, *overrides], return_hydra_config=hydra_node)


@functools.cache
def job_overrides(config: str) -> tuple[str, ...]:
    """The overrides Hydra's basic sweeper gives the config's job (its sweeper params, in order)."""
    params = compose_in(SWEEPS, config, [], hydra_node=True).hydra.sweeper.params
    return tuple(f"{k}={v}" for k, v in params.items())


@functools.cache
def compose_job(config: str):
    """The job config that ``python -m jaxrl_delay -m --config-dir sweeps --config-name <config>`` runs."""
    return compose_in(SWEEPS, config, job_overrides(config))


def test_every_study_job_is_a_config_and_every_config_a_job():
    assert set(study_configs()) == set(EXPECTED)
    assert set(study_configs().values()) == set(STUDIES)
    # The analysis modules read the same jobs.
    of = {s: {c for c, st in study_configs().items() if st == s} for s in STUDIES}
    assert {f"delay_curve_{j}" for j in delay_curve.JOBS} == of["delay_curve"]
    assert {f"safe_learner_{j}" for j in safe_learner.JOBS} == of["safe_learner"]
    assert {p["config"] for p in study.PARTS.values()} == set(EXPECTED)


@pytest.mark.parametrize("config", sorted(EXPECTED))
def test_each_job_composes_the_config_its_job_list_composed(config):
    new = OmegaConf.to_container(compose_job(config), resolve=True)
    old = OmegaConf.to_container(compose_in(ROOT / "conf", "config", [*EXPECTED[config], f"name={job_name(config)}"]),
                                 resolve=True)
    assert new == old


@pytest.mark.parametrize("config", sorted(EXPECTED))
def test_each_job_is_valid_and_lands_where_its_report_reads(config):
    study_name = study_configs()[config]
    cfg = compose_in(SWEEPS, config, job_overrides(config), hydra_node=True)
    assert cfg.hydra.sweep.dir == f"multirun/{study_name}"
    assert OmegaConf.select(cfg, "hydra.sweep.subdir") == job_name(config)  # the job's folder: its name
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher")
    callback = instantiate(cfg.hydra.callbacks.report)
    assert callback.render.__module__ == f"jaxrl_delay.analysis.{study_name}"
    job = compose_job(config)
    check_known_keys(job)
    validate(OmegaConf.to_object(job))


def test_the_cluster_launcher_replaces_joblib():
    cfg = compose_in(SWEEPS, "study_methods", ["hydra/launcher=submitit_slurm"], hydra_node=True)
    assert cfg.hydra.launcher._target_.endswith("SlurmLauncher")


# The archived runs in docs/ of each job: study parts in docs/study/<part>, the others in docs/<study>/<job>.
def docs_folder(config: str) -> Path:
    study_name = study_configs()[config]
    return ROOT / "docs" / study_name / job_name(config)


@pytest.mark.parametrize("config", sorted(EXPECTED))
def test_held_out_records_are_those_the_archived_run_used(config):
    resolved = docs_folder(config) / "config_resolved.yaml"
    if not resolved.exists():
        pytest.skip(f"no archived run of {config}")
    used = [Path(r).name for r in OmegaConf.load(resolved).eval.records]
    composed = [Path(r).name for r in OmegaConf.to_container(compose_job(config), resolve=True)["eval"]["records"]]
    assert composed == used
    assert OmegaConf.load(resolved).name == job_name(config)


def test_held_out_records_are_named_once():
    """The record lists live in conf/held_out/ only: no experiment or study config spells a record."""
    lists = {p.stem: OmegaConf.load(p).records for p in (ROOT / "conf" / "held_out").glob("*.yaml")}
    assert set(lists) == {"trained_on_synthetic", "trained_on_lucerne260"}
    files = [*(ROOT / "conf" / "experiment").glob("*.yaml"), *SWEEPS.glob("*.yaml")]
    assert not [p.name for p in files if ".AT2" in p.read_text()]
    for experiment in ("generalisation", "delay_curve_held_out"):
        cfg = OmegaConf.to_container(compose_in(ROOT / "conf", "config", [f"experiment={experiment}"]), resolve=True)
        assert [Path(r).name for r in cfg["eval"]["records"]] == [Path(r).name for r in lists["trained_on_synthetic"]]
