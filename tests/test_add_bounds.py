"""``python -m jaxrl_delay.run.add_bounds``: the bounds of a finished run that predates them."""

from __future__ import annotations

import json

import pytest
from test_runner_stages import make_cfg

from jaxrl_delay.run import runner
from jaxrl_delay.run.add_bounds import add_bounds
from jaxrl_delay.run.config import ConfigError

TINY = ["experiment=generalisation", "eval.records=[]", "env.episode_steps=120", "grid.seeds=[0]",
        "grid.delays=[0.0,0.3]", "agent=dqn", "train.episodes=2", "agent.buffer_transitions=240",
        "eval.every_episodes=1", "eval.chance_level=false", "eval.lqr=false", "figures=false"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    with_bounds = tmp_path_factory.mktemp("with")
    without = tmp_path_factory.mktemp("without")
    runner.run_experiment(make_cfg(TINY), with_bounds, log=lambda *_: None)
    runner.run_experiment(make_cfg([*TINY, "eval.bounds=false"]), without, log=lambda *_: None)
    return with_bounds, without


def test_added_bounds_are_the_runners_and_nothing_else_changes(runs):
    with_bounds, without = runs
    before = json.loads((without / "results.json").read_text())
    assert all("bounds" not in b for b in before["evaluations"].values())
    assert add_bounds(without, TINY)
    after = json.loads((without / "results.json").read_text())
    reference = json.loads((with_bounds / "results.json").read_text())
    for record, block in after["evaluations"].items():
        assert block.pop("bounds") == reference["evaluations"][record]["bounds"]
    assert after == before
    assert not add_bounds(without, TINY)  # already there: left as it is


def test_a_config_that_does_not_match_the_run_is_refused_and_nothing_is_written(runs, tmp_path):
    _, without = runs
    folder = tmp_path / "run"
    folder.mkdir()
    text = (without / "results.json").read_text()
    stripped = json.loads(text)
    for block in stripped["evaluations"].values():
        block.pop("bounds", None)
    (folder / "results.json").write_text(json.dumps(stripped))
    with pytest.raises(ConfigError, match="grid.delays"):
        add_bounds(folder, [*TINY, "grid.delays=[0.0]"])
    assert json.loads((folder / "results.json").read_text()) == stripped


def test_no_results_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no finished results"):
        add_bounds(tmp_path, TINY)
