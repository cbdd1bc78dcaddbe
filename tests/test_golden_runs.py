"""The numbers do not move: reference runs whose results.csv must stay digit-identical.

``tests/golden/<case>.csv`` is the results table each case below wrote on the machine that
``tests/golden/provenance.json`` describes (CPU model and package versions). A refactor must leave
every row, every value string included, as it was. XLA's CPU code depends on the processor and on
the jax/jaxlib release, and a trained policy amplifies a last-bit difference, so identity is
only promised on a machine like the recording one: elsewhere the test skips, saying what differs.
Regenerate with ``python tests/test_golden_runs.py --record`` only when a change is meant to move
the numbers, and say why in the commit.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

GOLDEN = Path(__file__).resolve().parent / "golden"
ROOT = Path(__file__).resolve().parents[1]

# case -> the command-line overrides, as a user writes them (the list of runs that must not move).
CASES = {
    "smoke": ["experiment=smoke"],
    "smoke_td3": ["experiment=smoke", "agent=td3", "env.action=continuous"],
    "benchmark_3story": ["experiment=benchmark_3story"],
    "cartpole": ["env=gymnax", "env.id=CartPole-v1", "grid.delays=[0,5]", "grid.seeds=[0,1]", "train.env_steps=20000"],
    "held_out": ["experiment=delay_curve_held_out", "grid.delays=[0.0,5.0]", "grid.seeds=[0,1]", "train.slots=10"],
    "pendulum_sac": ["env=gymnax", "env.id=Pendulum-v1", "agent=sac", "grid.delays=[0,2]", "grid.seeds=[0,1]",
                     "train.env_steps=20000"],
}
NEEDS_PEER_RECORDS = {"held_out"}  # scored on Lucerne 260/345 and El Centro, which do not ship


def machine() -> dict:
    import jax
    import jaxlib
    import numpy

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "jax": jax.__version__, "jaxlib": jaxlib.__version__, "numpy": numpy.__version__}


def run_case(case: str, folder: Path) -> list[list[str]]:
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    subprocess.run([sys.executable, "-m", "jaxrl_delay", *CASES[case], f"hydra.run.dir={folder}", "figures=false"],
                   cwd=folder.parent, env=env, check=True, capture_output=True, text=True)
    with open(folder / "results.csv", newline="") as f:
        return list(csv.reader(f))


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_results_are_digit_identical(case, tmp_path):
    recorded = json.loads((GOLDEN / "provenance.json").read_text())
    here = machine()
    if here != recorded:
        differs = {k: (recorded.get(k), v) for k, v in here.items() if recorded.get(k) != v}
        pytest.skip(f"golden numbers were recorded on another machine or release (recorded, here): {differs}")
    if case in NEEDS_PEER_RECORDS:
        from conftest import require_records

        require_records()
    with open(GOLDEN / f"{case}.csv", newline="") as f:
        expected = list(csv.reader(f))
    got = run_case(case, tmp_path / "run")
    assert got[0] == expected[0], f"{case}: results.csv columns changed"
    missing = [r for r in expected if r not in got]
    extra = [r for r in got if r not in expected]
    assert not missing and not extra, (f"{case}: {len(missing)} recorded rows differ or are gone, {len(extra)} new; "
                                       f"first recorded {missing[:2]}, first new {extra[:2]}")


if __name__ == "__main__" and sys.argv[1:] == ["--record"]:
    import tempfile

    GOLDEN.mkdir(exist_ok=True)
    for name in sorted(CASES):
        with tempfile.TemporaryDirectory() as tmp:
            rows = run_case(name, Path(tmp) / "run")
        with open(GOLDEN / f"{name}.csv", "w", newline="") as f:
            csv.writer(f, lineterminator="\n").writerows(rows)
        print(name, len(rows) - 1, "rows")
    (GOLDEN / "provenance.json").write_text(json.dumps(machine(), indent=1) + "\n")
