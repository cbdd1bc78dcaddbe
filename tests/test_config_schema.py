"""One source of defaults: the Hydra schema is derived from the library's dataclasses, and each
config group sets only its own node, so ``agent=X`` runs learner X."""

import dataclasses
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from jaxrl_delay.envs import structural as env
from jaxrl_delay.learn import dqn
from jaxrl_delay.learn.bpql import BPQLConfig
from jaxrl_delay.learn.sac import SACConfig
from jaxrl_delay.learn.td3 import TD3Config
from jaxrl_delay.run import config
from jaxrl_delay.run.tracking import TrackingConfig

ROOT = Path(__file__).resolve().parents[1]

# Fields that differ on purpose, and why.
# The agent group's label, its targets, what it observes, and its abstention (applied after training).
# The env group's id (env=structural runs StructuralControl-v0).
# The learner's name, and TD3's and SAC's own fields (checked against their classes below).
CONTINUOUS_ONLY = {"learner", "tau", "policy_delay", "exploration_noise", "target_noise", "noise_clip",
                   "init_temperature", "learn_temperature", "target_entropy"}
SCHEMA_ONLY = {"name", "methods", "observe", "abstain_margins", "validation_motions", "validation_intensities",
               "residual_on", "id"} | CONTINUOUS_ONLY
LIBRARY_ONLY = {"observe_pending", "observe_predicted", "residual"}  # set through agent.observe, agent.residual_on
DIFFERENT_DEFAULT = {"d_max_steps"}  # null in the schema: sized to the grid's longest delay


def defaults(cls) -> dict:
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


def plain(value):
    return list(value) if isinstance(value, (list, tuple)) else value


@pytest.mark.parametrize("schema, library", [(config.AgentConf, dqn.DQNConfig), (config.EnvConf, env.EnvConfig),
                                             (config.TrackingConf, TrackingConfig)])
def test_schema_has_the_library_fields_and_defaults(schema, library):
    ds, dl = defaults(schema), defaults(library)
    assert set(ds) - set(dl) <= SCHEMA_ONLY
    assert set(dl) - set(ds) <= LIBRARY_ONLY
    differ = {k for k in set(ds) & set(dl) if plain(ds[k]) != plain(dl[k])}
    assert differ <= DIFFERENT_DEFAULT, {k: (ds[k], dl[k]) for k in differ}


@pytest.mark.parametrize("library", [TD3Config, SACConfig])
def test_the_agent_schema_has_every_continuous_learner_field(library):
    """Every TD3/SAC field is an agent key; those DQN does not have carry the learner's default
    (agent=td3 and agent=sac set the shared ones to their own values)."""
    ds, dl = defaults(config.AgentConf), defaults(library)
    assert set(dl) <= set(ds)
    own = set(dl) - set(defaults(dqn.DQNConfig))
    assert own and own <= CONTINUOUS_ONLY
    assert {k: plain(ds[k]) for k in own} == {k: plain(dl[k]) for k in own}


def test_a_new_library_field_reaches_the_schema_with_its_default():
    @dataclasses.dataclass(frozen=True)
    class Library:
        widths: tuple[int, ...] = (3, 4)
        rate: float = 0.5
        label: str | None = None

    schema = config.schema_of(Library, name="LibrarySchema")
    node = OmegaConf.structured(schema)
    assert list(node.widths) == [3, 4] and node.rate == 0.5 and node.label is None
    node.widths = [7]
    built = config.library_config(Library, OmegaConf.to_object(node))
    assert built == Library(widths=(7,), rate=0.5, label=None)


@pytest.fixture(scope="module")
def hydra_compose():
    config.register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        yield lambda overrides: compose(config_name="config", overrides=overrides)


AGENTS = {  # group file -> (methods it runs, what it observes)
    "paper": (["one_step", "filtered"], "paper"),
    "dqn": (["one_step"], "paper"),
    "nstep": (["n_step"], "paper"),
    "delay_shifted": (["delay_shifted"], "paper"),
    "filtered": (["filtered"], "paper"),
    "delay_aware": (["one_step"], "pending"),
    "delay_predicted": (["one_step"], "predicted"),
    "delay_curve": (["one_step", "delay_shifted", "filtered"], "paper"),
    "safe": (["one_step"], "predicted"),
    "shifted": (["one_step", "delay_shifted"], "paper"),
    "delay_aware_wide": (["one_step"], "pending"),
}
# Continuous learners run on continuous envs only (tested below).


CONTINUOUS_AGENTS = {"td3": config.TD3Config, "sac": config.SACConfig, "bpql": BPQLConfig,
                     "sac_augmented": config.SACConfig, "sac_predicted": config.SACConfig,
                     "td3_predicted": config.TD3Config, "sac_safe": config.SACConfig,
                     "td3_safe": config.TD3Config, "sac_residual": config.SACConfig,
                     "sac_residual_safe": config.SACConfig, "td3_abstaining": config.TD3Config}  # group file -> its learner's config


BUILDING_AGENTS = {"td3_lqg_residual": "lqg", "sac_lqg_residual": "lqg",
                   "sac_lqg_residual_safe": "lqg"}  # group file -> its residual base (env=building only)


def test_every_agent_group_is_listed_here():
    assert {p.stem for p in (ROOT / "conf" / "agent").glob("*.yaml")} == \
        set(AGENTS) | set(CONTINUOUS_AGENTS) | set(BUILDING_AGENTS)


@pytest.mark.parametrize("agent", sorted(BUILDING_AGENTS))
def test_building_agents_are_refused_on_the_structural_env_naming_the_key(hydra_compose, agent):
    from jaxrl_delay.run import building_experiment

    cfg = OmegaConf.to_object(hydra_compose([f"agent={agent}", "env.action=continuous"]))
    assert cfg.agent.residual_on == BUILDING_AGENTS[agent]
    with pytest.raises(config.ConfigError, match="agent.residual_on"):
        config.validate(cfg)
    building_experiment.validate(OmegaConf.to_object(hydra_compose(["experiment=benchmark_3story", f"agent={agent}"])))


@pytest.mark.parametrize("agent", sorted(CONTINUOUS_AGENTS))
def test_continuous_agents_run_their_learner_on_continuous_envs(hydra_compose, agent):
    cfg = OmegaConf.to_object(hydra_compose([f"agent={agent}", "env.action=continuous"]))
    assert cfg.agent.name == agent and str(cfg.agent.learner) == agent.split("_")[0]
    assert list(cfg.agent.methods) == (["delay_shifted"] if agent == "bpql" else ["one_step"])
    env_config, learner_config, _ = config.validate(cfg)
    assert env_config.action == "continuous" and type(learner_config) is CONTINUOUS_AGENTS[agent]
    assert learner_config.hidden == (256, 256) and learner_config.train_every == 1
    from jaxrl_delay.run import gymnax_experiment

    pendulum = OmegaConf.to_object(hydra_compose(["env=gymnax", "env.id=Pendulum-v1", f"agent={agent}"]))
    if str(cfg.agent.observe) == "predicted":  # the Smith predictor's state needs the structure's model
        with pytest.raises(config.ConfigError, match="agent.observe"):
            gymnax_experiment.validate(pendulum)
    elif cfg.agent.abstain_margins:  # validated on synthetic ground motions
        with pytest.raises(config.ConfigError, match="agent.abstain_margins"):
            gymnax_experiment.validate(pendulum)
    else:
        gymnax_experiment.validate(pendulum)


# Continuous envs (a Box env, or env.action=continuous): a DQN agent is refused there (tested in test_continuous_runs).
CONTINUOUS_EXPERIMENTS = {"pendulum_delay", "continuous_curve", "continuous_curve_held_out",
                          "benchmark_3story", "benchmark_8story", "benchmark_20story"}  # the last three: env=building


@pytest.mark.parametrize("experiment", [None, *sorted(p.stem for p in (ROOT / "conf" / "experiment").glob("*.yaml")
                                                      if p.stem not in CONTINUOUS_EXPERIMENTS)])
@pytest.mark.parametrize("agent", sorted(AGENTS))
def test_agent_x_runs_learner_x_under_every_experiment(hydra_compose, agent, experiment):
    from jaxrl_delay.run.experiment import build_structure  # noqa: F401  (import check only)

    overrides = [f"agent={agent}"] + ([f"experiment={experiment}"] if experiment else [])
    cfg = OmegaConf.to_object(hydra_compose(overrides))
    methods, observe = AGENTS[agent]
    assert cfg.agent.name == agent and list(cfg.agent.methods) == methods and cfg.agent.observe == observe
    if not config.is_structural(cfg):  # env=gymnax (classic_control): a gymnax env has no predicted state
        if observe != "predicted":
            from jaxrl_delay.run import gymnax_experiment

            gymnax_experiment.validate(cfg)
        return
    env_config, _, _ = config.validate(cfg)
    assert env_config.observe_pending == (observe == "pending")
    assert env_config.observe_predicted == (observe == "predicted")


def test_the_main_job_compares_the_papers_two_learners(hydra_compose):
    cfg = hydra_compose([])
    assert cfg.agent.name == "paper" and list(cfg.agent.methods) == ["one_step", "filtered"]


def test_each_group_writes_only_its_own_node():
    """A group file that writes another group's keys is overridden silently by whichever comes
    later in the defaults list; only experiments (which compose groups) are global."""
    for group in ("agent", "grid", "structure", "ground_motion", "env"):
        for path in (ROOT / "conf" / group).glob("*.yaml"):
            assert "@package _global_" not in path.read_text(), path


def test_the_pendulum_study_runs_one_job_per_continuous_learner(hydra_compose):
    cfg = OmegaConf.to_object(hydra_compose(["experiment=pendulum_delay"]))
    assert cfg.env.id == "Pendulum-v1" and list(cfg.grid.delays) == [0, 1, 2, 4, 8] and len(cfg.grid.seeds) == 10
    from jaxrl_delay.run import gymnax_experiment

    for agent in ("sac", "sac_augmented", "bpql"):
        gymnax_experiment.validate(OmegaConf.to_object(hydra_compose(["experiment=pendulum_delay", f"agent={agent}"])))
