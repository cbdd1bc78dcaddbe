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
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import OmegaConf

from .. import stats
from ..files import write_text_atomic
from . import frame as F
from . import paired as P
from . import structural_run as S
from .tables import interval, table_lines, write_csv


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
    runs = F.summaries({p.name: p for p in job_dirs})
    if not runs:
        raise FileNotFoundError(f"{sweep_dir}: no job folder holds results.json yet")
    table = F.load({p.name: p for p in job_dirs})
    finished = {name: F.select(table, job=name) for name in runs}
    # Label each job by what the sweep varies (the overrides that differ between jobs).
    keys = sorted({k for o in overrides.values() for k in o})
    varying = [k for k in keys if len({o.get(k) for o in overrides.values()}) > 1] or keys
    label = {name: ", ".join(f"{k}={overrides[name].get(k, '(default)')}" for k in varying) for name in overrides}
    ref_name = next((n for n in finished if _matches(overrides[n], reference)), next(iter(finished)))

    rows = []
    metric = F.PEAKS[metric_key]
    for name, results in finished.items():
        paired = {}
        if name != ref_name:
            for p in P.paired_across(results, finished[ref_name], "job", "reference", metric=metric):
                paired[(p["record"], p["delay_s"], p["method"].split(" (")[0])] = p
        learner = results.learner[results.learner != ""].iloc[0]
        for r in S.results_rows(results, runs[name].get("acceleration", ""), learner, (metric_key,)):
            if S.is_model_based(r["method"]):
                continue
            p = paired.get((r["record"], r["delay_s"], r["method"]), {})
            final = r["improvement"]
            rows.append(dict(job=label[name], folder=name, record=r["record"], protocol=r["protocol"],
                             delay_s=r["delay_s"], method=r["method"], n=r["n"], final=final.mean,
                             final_low=final.low, final_high=final.high,
                             best=r["best"].mean if "best" in r else None,
                             chance=r["chance"].mean if "chance" in r else None,
                             vs_reference=p.get("mean_difference"), vs_reference_low=p.get("low"),
                             vs_reference_high=p.get("high"), p_sign_flip=p.get("p_sign_flip")))
    tested = [r for r in rows if r["p_sign_flip"] is not None]
    for r, rej in zip(tested, stats.holm_bonferroni([r["p_sign_flip"] for r in tested])):
        r["significant_holm"] = bool(rej)

    def diff(r):
        if r["vs_reference"] is None:
            return "reference" if r["folder"] == ref_name else ""
        return interval(r["vs_reference"], r["vs_reference_low"], r["vs_reference_high"]).format(signed=True)

    md = [f"# Sweep: {sweep_dir.name}", "",
          f"{len(finished)} of {len(job_dirs)} jobs finished. Peak-displacement improvement, % (mean and 95 % "
          f"bootstrap interval over seeds). Each job is paired by seed against the reference job "
          f"`{label[ref_name]}`; 'significant' is the sign-flip test after Holm's correction over every row.", "",
          *table_lines(["job", "record", "delay [s]", "method", "final %", "best of training %", "chance level %",
                        "job − reference, pp", "p", "significant"],
                       [[r["job"], f"{r['record']} ({r['protocol']})", f"{r['delay_s']:g}", r["method"],
                         interval(r["final"], r["final_low"], r["final_high"]).format(),
                         *("" if r[k] is None else f"{r[k]:.1f}" for k in ("best", "chance")), diff(r),
                         "" if r["p_sign_flip"] is None else f"{r['p_sign_flip']:.3f}",
                         {True: "yes", False: "no"}.get(r.get("significant_holm"), "")] for r in rows])]
    missing = [label[n] for n in overrides if n not in finished]
    if missing:
        md += ["Not finished (no results.json): " + "; ".join(f"`{m}`" for m in missing)]
    write_text_atomic(sweep_dir / "sweep.md", "\n".join(md) + "\n")
    write_csv(sweep_dir / "sweep.csv", rows)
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
