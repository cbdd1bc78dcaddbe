"""Add the two bounds to a finished run that predates them.

``python -m jaxrl_delay.run.add_bounds DIR [overrides ...]``: ``overrides`` are the run's own
(``python -m jaxrl_delay`` overrides, e.g. a study part's). The bounds depend on the structure,
the records, the delays and the env settings, never on training, so they are computed from the
config those overrides compose and written into ``DIR/results.json`` (atomically; the old file is
replaced only once every bound is computed). Nothing else in the results changes. The command
refuses a config whose delays, training motion or records differ from the run's, and leaves a
run that already has its bounds as it is.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from ..files import write_text_atomic
from .config import REPOSITORY, ConfigError, check_known_keys, register
from .experiment import build
from .runner import RESULTS, experiment_bounds, training_record_name


def compose_config(overrides: list[str]):
    register()
    with initialize_config_dir(config_dir=str(REPOSITORY / "conf"), version_base="1.3"):
        cfg = compose(config_name="config", overrides=list(overrides))
    check_known_keys(cfg)
    return OmegaConf.to_object(cfg)


def add_bounds(run_dir: Path, overrides: list[str]) -> bool:
    """Write the bounds into ``run_dir/results.json``; False if it already had them."""
    path = Path(run_dir) / RESULTS
    if not path.exists():
        raise FileNotFoundError(f"{path}: no finished results to add bounds to")
    results = json.loads(path.read_text())
    if all("bounds" in block for block in results["evaluations"].values()):
        return False
    exp = build(compose_config(overrides))
    records = list(results["evaluations"])
    delays = sorted({float(r["delay_s"]) for r in results["runs"]})
    if sorted(exp.env_params) != delays:
        raise ConfigError(f"grid.delays: the overrides give {sorted(exp.env_params)} but {path} ran {delays}")
    if training_record_name(exp) != records[0] or sorted(exp.eval_motions) != sorted(records[1:]):
        raise ConfigError(f"eval.records / ground_motion: the overrides give {[exp.motion.name, *exp.eval_motions]} "
                          f"but {path} scored {records}")
    for record, block in experiment_bounds(exp, records).items():
        results["evaluations"][record]["bounds"] = block
    write_text_atomic(path, json.dumps(results, default=lambda o: np.asarray(o).tolist()))
    return True


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        sys.exit(__doc__)
    try:
        added = add_bounds(Path(argv[0]), argv[1:])
    except (ConfigError, ValueError, FileNotFoundError) as err:  # one line naming the key or file, as the main job
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    print(f"{argv[0]}: {'bounds added' if added else 'already has its bounds'}")


if __name__ == "__main__":
    main()
