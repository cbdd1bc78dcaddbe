"""The command line and the Hydra callback every study report shares, and the studies' job lists.

A study is one multirun, ``python -m jaxrl_delay -m --config-name <study>``, over the files of
``sweeps/<study>_part/`` (one job each, written to ``multirun/<study>/<job>/``); its jobs are read
from there (:func:`jobs`), never listed again here.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[2]  # the repository (analysis/ -> jaxrl_delay/ -> root)
SWEEPS = Path(__file__).resolve().parents[1] / "sweeps"  # the packaged sweeps and studies (jaxrl_delay/sweeps)
ARCHIVE = ROOT / "docs" / "results"  # the archived runs: docs/results/<study>


def jobs(study: str) -> list[str]:
    """The jobs of ``sweeps/<study>.yaml``, in the order its multirun sweeps them (its
    ``+<study>_part`` parameter), each a file of ``sweeps/<study>_part/``."""
    group = f"{study}_part"
    swept = str(OmegaConf.load(SWEEPS / f"{study}.yaml").hydra.sweeper.params[f"+{group}"]).split(",")
    files = {p.stem for p in (SWEEPS / group).glob("*.yaml")}
    if set(swept) != files:
        raise ValueError(f"sweeps/{study}.yaml sweeps {sorted(swept)}, but sweeps/{group}/ holds {sorted(files)}")
    return swept


def part_file(study: str, job: str) -> Path:
    """The config of one job of a study: ``sweeps/<study>_part/<job>.yaml``."""
    return SWEEPS / f"{study}_part" / f"{job}.yaml"


def about(study: str, job: str) -> str:
    """What a job is: the comment atop its part file, after its ``<study> `<job>`:`` lead-in."""
    text = ""
    for line in part_file(study, job).read_text().splitlines()[1:]:  # after "# @package _global_"
        if not line.startswith("#"):
            break
        text += ("" if text.endswith("-") or not text else " ") + line[1:].strip()
    return text.split("`:", 1)[-1].strip().rstrip(".")


def shown(path: Path) -> str:
    """``path`` as a command run from the repository root spells it."""
    path = Path(os.path.abspath(path))
    return os.path.relpath(path, ROOT) if path.is_relative_to(ROOT) else str(path)


def default_folders(study: str) -> list[Path]:
    """The folder a study's multirun writes (``multirun/<study>``) and its archived run
    (``docs/results/<study>``), those that exist."""
    return [p for p in (ROOT / "multirun" / study, ARCHIVE / study) if p.is_dir()]


def regenerate_command(module: str, studies: dict[str, Path], report_args: str) -> str:
    """The shell line that runs every job of ``studies`` (``{study: the folder its multirun
    writes}``; finished jobs are read, not rerun) and then renders ``module``'s report."""
    runs = [f"python -m jaxrl_delay -m --config-name {study} hydra.sweep.dir={shown(folder)}"
            for study, folder in studies.items()]
    return "; ".join([*runs, f"python -m jaxrl_delay.analysis.{module} {report_args}"])


def regenerate_lines(command: str | None) -> list[str]:
    """A report's line giving the command that regenerates it (none without a command)."""
    return [f"Regenerate: `{command}` (finished jobs are read, not rerun).", ""] if command else []


def folders_parser(description: str, study: str) -> argparse.ArgumentParser:
    """The command line of a report renderer: the run folders to render."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("folders", nargs="*", type=Path,
                    help=f"run folders (default: multirun/{study} and docs/results/{study}, where they exist)")
    return ap


def parse_folders(ap: argparse.ArgumentParser, argv, study: str):
    """``ap``'s arguments, its folders defaulting to :func:`default_folders`; a missing folder is an error."""
    args = ap.parse_args(argv)
    args.folders = args.folders or default_folders(study)
    if not args.folders:
        ap.error(f"no run folder: neither multirun/{study} nor docs/results/{study} exists "
                 "(sweeps/README.md runs the jobs)")
    for folder in args.folders:
        if not folder.is_dir():
            ap.error(f"{folder}: not a folder")
    return args


class ReportCallback(Callback):
    """A Hydra callback that renders a report into the sweep folder when a multirun ends (it reads
    the finished jobs only). Subclasses set :meth:`render`."""

    def render(self, folder: Path) -> Path:
        raise NotImplementedError

    def on_multirun_end(self, config, **kwargs) -> None:
        try:
            print(f"report: {self.render(Path(config.hydra.sweep.dir))}")
        except (OSError, KeyError, ValueError) as err:
            print(f"report not written: {err!r}")


def report(module: str, doc: str, study: str, write, options=()):
    """A study report's Hydra callback class and its ``main(argv)``: ``write(folder, args)`` renders
    one folder's report and returns its path (``args``: the command line's options, ``options``
    as (flag, argparse keywords); the callback passes their defaults). ``module`` names the
    callback's home (``__name__``), where ``sweeps/<study>.yaml`` finds it."""

    def parser() -> argparse.ArgumentParser:
        ap = folders_parser(doc.splitlines()[0], study)
        for flag, keywords in options:
            ap.add_argument(flag, **keywords)
        return ap

    class Report(ReportCallback):
        __doc__ = f"Renders the report when the multirun of ``sweeps/{study}.yaml`` ends."

        def render(self, folder: Path) -> Path:
            return write(folder, parser().parse_args([]))

    def main(argv=None) -> None:
        args = parse_folders(parser(), argv, study)
        for folder in args.folders:
            print(f"report: {write(folder, args)}")

    Report.__module__, Report.__qualname__ = module, "Report"
    Report.render.__module__ = main.__module__ = module
    return Report, main
