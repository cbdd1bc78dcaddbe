"""``python -m jaxrl_delay [overrides]``: the Hydra entry point.

Without overrides it runs the paper's protocol (delays 0, 5, 10 s x one-step and filtered
DQN x 5 seeds on the ``paper_matched`` structure) on the embedded synthetic motion, and
writes its results into the Hydra run directory. ``experiment=smoke`` runs the same
pipeline in about a minute.

The configs (``jaxrl_delay/conf``) and the ready sweeps and studies (``jaxrl_delay/sweeps``) ship
inside the package: without ``--config-dir`` the packaged sweeps folder is on the search path, so
``python -m jaxrl_delay -m --config-name study`` runs from any folder.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# XLA:CPU runs faster with the run axis split over two host devices on a 2-core machine (measured
# about 2.8x at 30 runs, with bit-identical results); this must be set before jax is imported.
_FLAGS = os.environ.get("XLA_FLAGS", "")
if "--xla_force_host_platform_device_count" not in _FLAGS and (os.cpu_count() or 1) > 1:
    os.environ["XLA_FLAGS"] = f"{_FLAGS} --xla_force_host_platform_device_count={min(os.cpu_count(), 2)}".strip()

import logging  # noqa: E402

import hydra  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402

from .data import RecordNotFound  # noqa: E402
from .run.config import Config, ConfigError, check_known_keys, register  # noqa: E402
from .run.records import check_records  # noqa: E402
from .run.tracking import TrackingDependencyError  # noqa: E402

CONF_DIR = Path(__file__).resolve().parent / "conf"  # the configs (the primary config path)
SWEEPS_DIR = Path(__file__).resolve().parent / "sweeps"  # the ready sweeps and studies (--config-dir)
CONFIG_DIR_FLAGS = ("--config-dir", "-cd")

register()


def with_sweeps(argv: list[str]) -> list[str]:
    """``argv`` with ``--config-dir=<the packaged sweeps>`` appended, unless it names a config dir."""
    given = any(a in CONFIG_DIR_FLAGS or a.startswith(tuple(f + "=" for f in CONFIG_DIR_FLAGS)) for a in argv[1:])
    return list(argv) if given else [*argv, f"--config-dir={SWEEPS_DIR}"]


def main(argv: list[str] | None = None) -> None:
    """The command line (``python -m jaxrl_delay``, ``jaxrl-delay``; ``argv``: the overrides, else
    ``sys.argv[1:]``): the Hydra app, with the packaged sweeps folder on the search path when no
    ``--config-dir`` is given. Old names of agents and keys are upgraded wherever Hydra composes a
    config (:func:`jaxrl_delay.renamed.upgrade_in_hydra`, each with a warning)."""
    sys.argv = with_sweeps([sys.argv[0], *(sys.argv[1:] if argv is None else argv)])
    app()


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def app(cfg: DictConfig) -> None:
    logging.getLogger("jax._src.xla_bridge").setLevel(logging.WARNING)  # "no TPU found" is not news
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        check_known_keys(cfg)
        typed: Config = OmegaConf.to_object(cfg)
        run_and_report(typed, out_dir)
    except (ConfigError, ValueError, TrackingDependencyError, RecordNotFound) as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)


def run_and_report(cfg: Config, out_dir: Path) -> dict:
    """Run (or resume) the experiment, then write its tables and figures unless they exist."""
    check_records(cfg)  # a missing record fails here, before anything is built or compiled
    from .analysis import report
    from .run.runner import run_experiment

    results = run_experiment(cfg, out_dir)
    if not (out_dir / "results.md").exists():
        report.write_report(out_dir, results)
        if cfg.figures:
            report.write_figures(out_dir, results)
    print(f"tables: {out_dir / 'results.md'}")
    return results


if __name__ == "__main__":
    main()
