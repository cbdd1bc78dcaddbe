"""One table for a whole multirun sweep: every job's final, best-of and chance numbers side by side,
each job paired by seed against a reference job.

Written by the Hydra callback :class:`SweepTable` when a multirun ends (the ready sweeps in
``sweeps/`` enable it), or by hand for any sweep folder::

    python -m jaxrl_delay.analysis.sweep_table multirun/sweep_target_sync --reference agent.target_period_episodes=1

It writes ``sweep.md`` and ``sweep.csv`` into the sweep folder. Jobs are the sub-folders that hold a
``results.json``; a job still running or failed is listed as missing, never guessed.
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import OmegaConf

from .. import stats
from ..files import write_text_atomic
from . import report


def _job_overrides(job_dir: Path) -> dict[str, str]:
    """The job's command-line overrides (Hydra's ``.hydra/overrides.yaml``), as key -> value."""
    path = job_dir / ".hydra" / "overrides.yaml"
    items = list(OmegaConf.load(path)) if path.exists() else [job_dir.name]
    out = {}
    for item in items:
        key, _, value = str(item).partition("=")
        out[key.lstrip("+~")] = value
    return out


def _matches(overrides: dict[str, str], reference: str | None) -> bool:
    if not reference:
        return False
    want = dict(item.split("=", 1) for item in reference.split(";") if "=" in item)
    return all(overrides.get(k) == v for k, v in want.items())


def collect(sweep_dir: Path, reference: str | None = None, metric_key: str = "displacement") -> Path:
    """Write ``sweep.md``/``sweep.csv`` for the jobs under ``sweep_dir``.

    ``reference`` picks the job every other job is paired against: ``key=value`` pairs joined by
    ``;`` (for example ``env.force_penalty=0.005;env.force_unit=kN``); if None or if no job
    matches, the first job in folder order is the reference.
    """
    sweep_dir = Path(sweep_dir)
    job_dirs = sorted(p for p in sweep_dir.iterdir() if p.is_dir() and not p.name.startswith("."))
    overrides = {p.name: _job_overrides(p) for p in job_dirs}
    finished = {p.name: report.load_run(p) for p in job_dirs if (p / "results.json").exists()}
    if not finished:
        raise FileNotFoundError(f"{sweep_dir}: no job folder holds results.json yet")
    # Label each job by what the sweep varies (the overrides that differ between jobs).
    keys = sorted({k for o in overrides.values() for k in o})
    varying = [k for k in keys if len({o.get(k) for o in overrides.values()}) > 1] or keys
    label = {name: ", ".join(f"{k}={overrides[name].get(k, '(default)')}" for k in varying) for name in overrides}
    ref_name = next((n for n in finished if _matches(overrides[n], reference)), next(iter(finished)))

    rows = []
    for name, results in finished.items():
        paired = {}
        if name != ref_name:
            for p in report.paired_across(results, finished[ref_name], "job", "reference", metric_key=metric_key):
                paired[(p["record"], p["delay_s"], p["method"].split(" (")[0])] = p
        for r in report.results_rows(results):
            if r["quantity"] != "Peak Dis." or report.is_model_based(r["method"]):
                continue
            p = paired.get((r["record"], r["delay_s"], r["method"]))
            rows.append(dict(job=label[name], folder=name, record=r["record"], protocol=r["protocol"],
                             delay_s=r["delay_s"], method=r["method"], n=r["n"],
                             final=r["improvement"], final_low=r["improvement_low"], final_high=r["improvement_high"],
                             best=r.get("best"), chance=r.get("chance"),
                             vs_reference=p["mean_difference"] if p else None,
                             vs_reference_low=p["low"] if p else None, vs_reference_high=p["high"] if p else None,
                             p_sign_flip=p["p_sign_flip"] if p else None))
    tested = [r for r in rows if r["p_sign_flip"] is not None]
    for r, rej in zip(tested, stats.holm_bonferroni([r["p_sign_flip"] for r in tested])):
        r["significant_holm"] = bool(rej)

    def num(v, digits=1):
        return "" if v is None else f"{v:.{digits}f}"

    md = [f"# Sweep: {sweep_dir.name}", "",
          f"{len(finished)} of {len(job_dirs)} jobs finished. Peak-displacement improvement, % (mean and 95 % "
          f"bootstrap interval over seeds). Each job is paired by seed against the reference job "
          f"`{label[ref_name]}`; 'significant' is the sign-flip test after Holm's correction over every row.", "",
          "| job | record | delay [s] | method | final % | best of training % | chance level % | "
          "job − reference, pp | p | significant |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        diff = (f"{r['vs_reference']:+.1f} [{r['vs_reference_low']:.1f}, {r['vs_reference_high']:.1f}]"
                if r["vs_reference"] is not None else "reference" if r["folder"] == ref_name else "")
        sig = "" if "significant_holm" not in r else "yes" if r["significant_holm"] else "no"
        md.append(f"| {r['job']} | {r['record']} ({r['protocol']}) | {r['delay_s']:g} | {r['method']} | "
                  f"{num(r['final'])} [{num(r['final_low'])}, {num(r['final_high'])}] | {num(r['best'])} | "
                  f"{num(r['chance'])} | {diff} | {num(r['p_sign_flip'], 3)} | {sig} |")
    missing = [label[n] for n in overrides if n not in finished]
    if missing:
        md += ["", "Not finished (no results.json): " + "; ".join(f"`{m}`" for m in missing)]
    write_text_atomic(sweep_dir / "sweep.md", "\n".join(md) + "\n")
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]) + (["significant_holm"] if tested else []),
                            extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(sweep_dir / "sweep.csv", buf.getvalue())
    return sweep_dir / "sweep.md"


class SweepTable(Callback):
    """Hydra callback: write the sweep's table when a multirun ends.

    Enable it in a sweep config::

        hydra:
          callbacks:
            sweep_table:
              _target_: jaxrl_delay.analysis.sweep_table.SweepTable
              reference: agent.target_period_episodes=1
    """

    def __init__(self, reference: str | None = None) -> None:
        self.reference = reference

    def on_multirun_end(self, config, **kwargs) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        try:
            print(f"sweep table: {collect(sweep_dir, self.reference)}")
        except FileNotFoundError as err:
            print(f"sweep table not written: {err}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep_dir")
    ap.add_argument("--reference", default=None, help="key=value[;key=value...] of the reference job")
    args = ap.parse_args(argv)
    print(collect(Path(args.sweep_dir), args.reference))


if __name__ == "__main__":
    main()
