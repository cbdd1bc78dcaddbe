"""What every benchmark script sets up before it times: the host devices, and the experiment it
measures, composed and built by the package as ``python -m jaxrl_delay`` builds it."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

CONF = Path(__file__).resolve().parents[1] / "jaxrl_delay" / "conf"


def configure_xla(devices: int = 2, extra: str = "") -> None:
    """Ask XLA:CPU for ``devices`` host devices (plus ``extra`` flags), on the CPU. Before jax is imported."""
    if "jax" in sys.modules:
        raise RuntimeError("configure_xla must run before jax is imported")
    flags = re.sub(r"--xla_force_host_platform_device_count=\S+", "", os.environ.get("XLA_FLAGS", ""))
    parts = (flags.strip(), f"--xla_force_host_platform_device_count={devices}", extra.strip())
    os.environ["XLA_FLAGS"] = " ".join(f for f in parts if f)
    os.environ.setdefault("JAX_PLATFORMS", "cpu")


def compose(overrides: list[str]):
    """The typed config that ``python -m jaxrl_delay <overrides>`` runs (``figures=false`` added; old
    names upgraded as the command line upgrades them)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from omegaconf import OmegaConf

    from jaxrl_delay.renamed import upgrade_overrides
    from jaxrl_delay.run.config import register

    register()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = hydra_compose(config_name="config", overrides=upgrade_overrides([*overrides, "figures=false"]))
    return OmegaConf.to_object(cfg)


def experiment(overrides: list[str]):
    """The experiment the runner builds for ``overrides``: its runs, run params and train spec."""
    from jaxrl_delay.run.runner import build_experiment

    return build_experiment(compose(overrides))
