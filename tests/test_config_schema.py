"""One source of defaults: the Hydra schema is derived from the library's dataclasses; the agent is
chosen in orthogonal groups (``agent=<learner> observe=... residual=... abstain=... methods=...``),
each writing only its own node; a bad value is refused naming its key; and the old agent names and
keys still compose, each with a FutureWarning that names the new choice."""

import dataclasses
import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from jaxrl_delay import renamed
from jaxrl_delay.envs import structural as env
from jaxrl_delay.learn import registry
from jaxrl_delay.run import config, families, gymnax_experiment
from jaxrl_delay.run.tracking import TrackingConfig

ROOT = Path(__file__).resolve().parents[1]
BUILT_IN = ("dqn", "td3", "sac", "bpql")

# Fields that differ on purpose, and why: the learner node's name and label (agent.learner,
# agent.name), the env's id (env=structural runs StructuralControl-v0); what the learner observes
# and the residual flag are set through the top-level observe and residual keys.
SCHEMA_ONLY = {"learner", "name", "id"}
LIBRARY_ONLY = {"observe_pending", "observe_predicted", "residual"}
DIFFERENT_DEFAULT = {"d_max_steps"}  # null in the schema: sized to the grid's longest delay
LIBRARY_KEY = {key: name for name, key in config.SLOT_KEYS.items()}  # agent.*_slots -> the library's *_episodes


def defaults(cls, keys=None) -> dict:
    out = {}
    for f in dataclasses.fields(cls):
        name = (keys or {}).get(f.name, f.name)
        if f.default is not dataclasses.MISSING:
            out[name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[name] = f.default_factory()
    return out


def plain(value):
    return list(value) if isinstance(value, (list, tuple)) else value


def pairs():
    config.register()
    learners = [(config.LEARNER_SCHEMAS[n], registry.entry(n).config_type) for n in BUILT_IN]
    return [*learners, (config.EnvConf, env.EnvConfig), (config.TrackingConf, TrackingConfig)]


@pytest.mark.parametrize("schema, library", pairs(), ids=lambda c: c.__name__)
def test_schema_has_the_library_fields_and_defaults(schema, library):
    ds, dl = defaults(schema, LIBRARY_KEY), defaults(library)
    assert set(ds) - set(dl) <= SCHEMA_ONLY
    assert set(dl) - set(ds) <= LIBRARY_ONLY
    differ = {k for k in set(ds) & set(dl) if plain(ds[k]) != plain(dl[k])}
    assert differ <= DIFFERENT_DEFAULT, {k: (ds[k], dl[k]) for k in differ}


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


def test_conf_agent_holds_one_file_per_learner():
    stems = {p.stem for p in (ROOT / "conf" / "agent").glob("*.yaml")}
    assert stems == set(BUILT_IN) and set(BUILT_IN) <= set(registry.names())


def validate(cfg):
    """The validation of ``cfg``'s env family; returns what it returns."""
    return families.family_of(cfg).validate(cfg)


def compose_quietly(hydra_compose, overrides):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        return hydra_compose(overrides)


# Each old agent name: (learner, methods, observe, residual, abstains), read from the agent files it
# once was. The ones with a residual on the LQG run on a building; the other continuous ones on the
# structural env's continuous force.
OLD_AGENTS = {
    "paper": ("dqn", ["one_step", "filtered"], "paper", "none", False),
    "dqn": ("dqn", ["one_step"], "paper", "none", False),
    "nstep": ("dqn", ["n_step"], "paper", "none", False),
    "filtered": ("dqn", ["filtered"], "paper", "none", False),
    "delay_shifted": ("dqn", ["delay_shifted"], "paper", "none", False),
    "delay_curve": ("dqn", ["one_step", "delay_shifted", "filtered"], "paper", "none", False),
    "shifted": ("dqn", ["one_step", "delay_shifted"], "paper", "none", False),
    "delay_aware": ("dqn", ["one_step"], "pending", "none", False),
    "delay_aware_wide": ("dqn", ["one_step"], "pending", "none", False),
    "delay_predicted": ("dqn", ["one_step"], "predicted", "none", False),
    "safe": ("dqn", ["one_step"], "predicted", "none", True),
    "td3": ("td3", ["one_step"], "paper", "none", False),
    "td3_predicted": ("td3", ["one_step"], "predicted", "none", False),
    "td3_safe": ("td3", ["one_step"], "predicted", "none", True),
    "td3_abstaining": ("td3", ["one_step"], "paper", "none", True),
    "td3_lqg_residual": ("td3", ["one_step"], "paper", "lqg", False),
    "sac": ("sac", ["one_step"], "paper", "none", False),
    "sac_augmented": ("sac", ["one_step"], "pending", "none", False),
    "sac_predicted": ("sac", ["one_step"], "predicted", "none", False),
    "sac_safe": ("sac", ["one_step"], "predicted", "none", True),
    "sac_residual": ("sac", ["one_step"], "predicted", "lqr_tuned", False),
    "sac_residual_safe": ("sac", ["one_step"], "predicted", "lqr_tuned", True),
    "sac_lqg_residual": ("sac", ["one_step"], "paper", "lqg", False),
    "sac_lqg_residual_safe": ("sac", ["one_step"], "paper", "lqg", True),
    "bpql": ("bpql", ["delay_shifted"], "pending", "none", False),
}


def context(old: str) -> list[str]:
    learner, _, _, residual, _ = OLD_AGENTS[old]
    if residual == "lqg":
        return ["experiment=benchmark_3story"]
    return [] if learner == "dqn" else ["env.action=continuous"]


def test_every_old_agent_name_is_in_the_table_and_the_docs():
    assert set(renamed.AGENTS) == set(OLD_AGENTS)
    docs = (ROOT / "docs" / "configuration.md").read_text()
    for old, new in renamed.AGENTS.items():
        assert f"| `agent={old}` | `{new}` |" in docs, old


@pytest.mark.parametrize("old", sorted(OLD_AGENTS))
def test_an_old_agent_name_is_its_combination_with_a_warning(hydra_compose, old):
    new = renamed.AGENTS[old]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cfg = hydra_compose([f"agent={old}", *context(old)])
    said = [str(w.message) for w in caught if issubclass(w.category, FutureWarning)]
    if old in renamed.LEARNERS:  # a learner's name: agent=td3 is still the learner, no warning
        assert not said, said
    else:
        assert any(f"agent={old} is renamed {new}" in s for s in said), said
    learner, methods, observe, residual, abstains = OLD_AGENTS[old]
    assert (str(cfg.agent.learner), config.methods_of(cfg), str(cfg.observe), str(cfg.residual)) == \
        (learner, methods, observe, residual)
    assert bool(cfg.abstain.margins) == abstains
    assert config.agent_label(cfg) == old  # the results keep the old name as their agent label
    direct = hydra_compose([*new.split(), *context(old)])  # the new names alone: the same config
    assert OmegaConf.to_container(OmegaConf.structured(direct)) == OmegaConf.to_container(OmegaConf.structured(cfg))
    validate(cfg)


def test_a_composed_config_unpickles_in_a_fresh_process(hydra_compose, tmp_path):
    """A launcher's worker (joblib, submitit) unpickles the config before it registers any learner."""
    path = tmp_path / "cfg.pickle"
    path.write_bytes(pickle.dumps(hydra_compose(["agent=sac", "env.action=continuous"])))
    code = f"import pickle; print(type(pickle.loads(open({str(path)!r}, 'rb').read()).agent).__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "AgentConf_sac"


def test_a_sweep_over_old_agent_names_composes_each_job_as_its_combination(hydra_compose):
    """The basic sweeper splits ``agent=safe,td3,sac_lqg_residual`` (from the command line or
    ``hydra.sweeper.params``) into one job each; each job's config is composed from its own
    overrides, so each old name becomes its own combination, even where they differ in more than
    the learner."""
    parsed = OverridesParser.create().parse_overrides(["agent=safe,td3,sac_residual", "grid.seeds=[0]"])
    (batch,) = BasicSweeper.split_arguments(parsed, None)
    labels = [config.agent_label(compose_quietly(hydra_compose, job)) for job in batch]
    assert labels == ["safe", "td3", "sac_residual"]


@pytest.mark.parametrize("old, value, check", [
    ("train.episodes", "7", lambda c: c.train.slots == 7),
    ("train.chunk_episodes", "3", lambda c: c.train.chunk_slots == 3),
    ("eval.every_episodes", "4", lambda c: c.eval.every_slots == 4),
    ("agent.target_period_episodes", "5", lambda c: config.learner_config(c).target_period_episodes == 5),
    ("agent.learning_starts_episodes", "2", lambda c: config.learner_config(c).learning_starts_episodes == 2),
    ("agent.methods", "[filtered]", lambda c: config.methods_of(c) == ["filtered"]),
    ("agent.observe", "pending", lambda c: c.observe == "pending"),
    ("agent.residual_on", "causal_lqr", lambda c: config.residual_base(c) == "lqr_tuned"),
    ("agent.abstain_margins", "[0.1]", lambda c: list(c.abstain.margins) == [0.1]),
    ("agent.validation_motions", "3", lambda c: c.abstain.validation_motions == 3),
    ("agent.validation_intensities", "[0.5]", lambda c: list(c.abstain.validation_intensities) == [0.5]),
])
def test_an_old_key_is_its_new_key_with_a_warning_naming_it(hydra_compose, old, value, check):
    new = renamed.KEYS[old]
    with pytest.warns(FutureWarning, match=f"{old} is renamed {new}"):
        cfg = hydra_compose([f"{old}={value}"])
    assert check(cfg)


@pytest.mark.parametrize("key", ["protocol", "paper_reference"])
def test_a_dead_key_warns_that_it_is_ignored(hydra_compose, key):
    with pytest.warns(FutureWarning, match=f"{key} does nothing and is ignored"):
        cfg = hydra_compose([f"{key}=held_out", "train.slots=3"])
    assert cfg.train.slots == 3 and not hasattr(cfg, key)


@pytest.mark.parametrize("override, key", [
    ("observe=predictd", "observe"), ("residual=lqr", "residual"), ("env.action=sideways", "env.action"),
    ("target.scaling=max", "target.scaling"), ("methods.names=[one_step,two_step]", "methods.names"),
    ("structure.preset=tower", "structure.preset"), ("ground_motion.units=ft", "ground_motion.units"),
])
def test_an_enum_key_refuses_a_bad_value_naming_the_key(hydra_compose, override, key):
    with pytest.raises(ConfigCompositionException) as err:
        hydra_compose([override])
    assert key in str(err.value) + str(err.value.__cause__)


@pytest.mark.parametrize("overrides, key", [
    (["grid.seeds=[]"], "grid.seeds"),
    (["grid.delays=[-1.0]"], "grid.delays"),
    (["train.slots=0"], "train.slots"),
    (["abstain=validated", "abstain.margins=[-0.1]"], "abstain.margins"),
    (["methods.names=[]"], "methods.names"),
    (["agent.learner=td3"], "agent.learner"),  # the dqn node under td3's name
    (["agent=td3"], "env.action"),  # a continuous learner on the 11 force levels
    (["agent=bpql", "env.action=continuous", "methods=one_step"], "methods.names"),
    (["agent=sac", "env.action=continuous", "residual=lqg"], "residual"),  # lqg is env=building's
    (["residual=lqr_tuned"], "residual"),  # a residual corrects a continuous force
    (["+agent.widths=[3]"], "agent.widths"),  # an unknown key, added past struct mode
])
def test_an_impossible_value_is_refused_naming_the_key(hydra_compose, overrides, key):
    with pytest.raises(config.ConfigError, match=f"^{key}"):
        validate(hydra_compose(overrides))


@pytest.mark.parametrize("learner", ["td3", "sac", "bpql"])
def test_a_continuous_learner_runs_its_own_config_on_a_continuous_env(hydra_compose, learner):
    extra = ["methods=delay_shifted", "observe=pending"] if learner == "bpql" else []
    cfg = hydra_compose([f"agent={learner}", "env.action=continuous", *extra])
    env_config, learner_config, _ = config.validate(cfg)
    assert env_config.action == "continuous" and type(learner_config) is registry.entry(learner).config_type
    assert learner_config.hidden == (256, 256) and learner_config.train_every == 1
    assert learner_config.learning_rate == 1.0e-3  # conf/agent/<learner>.yaml's, over the library's default
    gymnax_experiment.validate(hydra_compose(["env=gymnax", "env.id=Pendulum-v1", f"agent={learner}", *extra]))


@pytest.mark.parametrize("overrides, key", [(["observe=predicted"], "observe"),
                                             (["abstain=validated"], "abstain.margins")])
def test_a_gymnax_env_refuses_what_needs_the_structure(hydra_compose, overrides, key):
    """The Smith predictor's state needs the structure's model; abstention is validated on
    synthetic ground motions."""
    with pytest.raises(config.ConfigError, match=key):
        gymnax_experiment.validate(hydra_compose(["env=gymnax", "env.id=Pendulum-v1", "agent=sac", *overrides]))


DQN_AGENTS = sorted(old for old, (learner, *_) in OLD_AGENTS.items() if learner == "dqn")
CONTINUOUS_EXPERIMENTS = {"pendulum_delay", "continuous_curve", "continuous_curve_held_out", "benchmark",
                          "benchmark_3story", "benchmark_8story", "benchmark_20story",
                          "benchmark_20story_nonlinear"}  # the benchmark*: env=building, env=building_yielding


@pytest.mark.parametrize("experiment", [None, *sorted(p.stem for p in (ROOT / "conf" / "experiment").glob("*.yaml")
                                                      if p.stem not in CONTINUOUS_EXPERIMENTS)])
@pytest.mark.parametrize("old", DQN_AGENTS)
def test_an_old_dqn_agent_runs_under_every_experiment(hydra_compose, old, experiment):
    cfg = compose_quietly(hydra_compose, [f"agent={old}"] + ([f"experiment={experiment}"] if experiment else []))
    _, methods, observe, _, _ = OLD_AGENTS[old]
    assert config.agent_label(cfg) == old and config.methods_of(cfg) == methods and cfg.observe == observe
    if not config.is_structural(cfg):  # env=gymnax (classic_control): a gymnax env has no predicted state
        if observe != "predicted" and not cfg.abstain.margins:
            gymnax_experiment.validate(cfg)
        return
    env_config, _, _ = config.validate(cfg)
    assert env_config.observe_pending == (observe == "pending")
    assert env_config.observe_predicted == (observe == "predicted")


@pytest.mark.parametrize("experiment", sorted(p.stem for p in (ROOT / "conf" / "experiment").glob("*.yaml")))
def test_every_experiment_is_valid_with_its_own_learner(hydra_compose, experiment):
    validate(hydra_compose([f"experiment={experiment}"]))


def test_the_main_job_compares_the_papers_two_learners(hydra_compose):
    cfg = hydra_compose([])
    assert config.agent_label(cfg) == "paper" and config.methods_of(cfg) == ["one_step", "filtered"]


def test_each_group_writes_only_its_own_node():
    """A group file that writes another group's keys is overridden silently by whichever comes
    later in the defaults list; only experiments and the jobs of a multirun (which compose groups)
    are global. held_out writes the eval node's records (docs/configuration.md says why)."""
    for group in ("agent", "grid", "structure", "ground_motion", "env", "methods", "abstain"):
        for path in (ROOT / "conf" / group).glob("*.yaml"):
            assert "@package" not in path.read_text(), path
    for path in (ROOT / "conf" / "held_out").glob("*.yaml"):
        text = path.read_text()
        assert text.startswith("# @package eval\n") and set(OmegaConf.load(path)) == {"records"}, path


def test_the_pendulum_study_runs_one_job_per_continuous_learner(hydra_compose):
    cfg = hydra_compose(["experiment=pendulum_delay"])
    assert cfg.env.id == "Pendulum-v1" and list(cfg.grid.delays) == [0, 1, 2, 4, 8] and len(cfg.grid.seeds) == 10
    for part, learner in (("sac", "sac"), ("sac_augmented", "sac"), ("bpql", "bpql")):
        job = hydra_compose(["experiment=pendulum_delay", f"+learner_part={part}"])
        assert config.agent_label(job) == part and str(job.agent.learner) == learner
        gymnax_experiment.validate(job)
