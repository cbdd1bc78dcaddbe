"""A study's parts as its report shows them: each part's run folder, its overrides (those its job was
launched with, each part file it selects, ``+<study>_part=<job>``, spelled out as the overrides it
stands for) and its description (its part file's comment, with what its config fixes)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from . import cli
from .cli import part_file

CONF = Path(__file__).resolve().parents[1] / "conf"
SPELLED_OUT = ("study_setup",)  # groups a part file adds whose keys its overrides spell out (seeds, slots)


def _shown_override(item: str, folder: Path) -> str:
    """An override as the report shows it: a held-out record list (``+held_out=X``) as the records
    the run was scored on (its ``config_resolved.yaml``), as ``eval.records=[...]``."""
    resolved = folder / "config_resolved.yaml"
    if item.lstrip("+").startswith("held_out=") and resolved.exists():
        return "eval.records=[" + ",".join(OmegaConf.load(resolved).eval.records) + "]"
    return item


def _value(v: Any) -> str:
    """A config value as an override spells it."""
    if isinstance(v, bool):
        return str(v).lower()
    if v is None:
        return "null"
    if isinstance(v, list):
        return "[" + ",".join(_value(x) for x in v) + "]"
    return str(v)


def _flat(node: dict, prefix: str = "") -> list[str]:
    out = []
    for k, v in node.items():
        out += _flat(v, f"{prefix}{k}.") if isinstance(v, dict) else [f"{prefix}{k}={_value(v)}"]
    return out


def _merged(*lists: list[str]) -> list[str]:
    """Overrides in order, a later one of the same key in the place of the first."""
    out: dict[str, str] = {}
    for item in (o for items in lists for o in items):
        out[item.partition("=")[0]] = item
    return list(out.values())


def group_overrides(group: str, option: str) -> list[str]:
    """The keys of ``conf/<group>/<option>.yaml`` as overrides, after those of the configs of its
    own group it builds on (its ``defaults``)."""
    cfg = OmegaConf.to_container(OmegaConf.load(CONF / group / f"{option}.yaml"))
    inherited = [group_overrides(group, e) for e in cfg.pop("defaults", []) if isinstance(e, str) and e != "_self_"]
    return _merged(*inherited, _flat(cfg))


def file_overrides(path: Path) -> list[str]:
    """What a job's part file stands for, as overrides of the main config: the keys of the groups of
    :data:`SPELLED_OUT` it adds, its group choices (``override /experiment: X`` as ``experiment=X``),
    its keys, then the other groups it adds (``/held_out: X`` as ``+held_out=X``). The job's
    ``name`` (its folder) is left out."""
    cfg = OmegaConf.to_container(OmegaConf.load(path))
    spelled, choices, added = [], [], []
    for entry in cfg.pop("defaults", []):
        if isinstance(entry, str):  # _self_, or a config of the file's own group
            added += [] if entry == "_self_" else [entry]
            continue
        ((key, option),) = entry.items()
        if key.startswith("override "):
            choices.append(f"{key.removeprefix('override ').strip().lstrip('/')}={option}")
        elif key.lstrip("/") in SPELLED_OUT:
            spelled += group_overrides(key.lstrip("/"), option)
        else:
            added.append(f"+{key.lstrip('/')}={option}")
    cfg.pop("name", None)
    return _merged(spelled, choices, _flat(cfg), added)


def _selected_part(item: str) -> Path | None:
    """The part file an override selects (``+<study>_part=<job>``), if it selects one that exists."""
    group, _, job = item.lstrip("+").partition("=")
    path = part_file(group.removesuffix("_part"), job)
    return path if group.endswith("_part") and path.exists() else None


def expanded_overrides(items: list[str]) -> list[str]:
    """A job's overrides with each part it selects (``+<study>_part=<job>``) replaced by what its file
    stands for (:func:`file_overrides`); the job's other overrides (given on the command line) win
    over those, in place. The job's ``name`` is left out."""
    out: dict[str, str] = {}
    for path in filter(None, map(_selected_part, items)):
        out.update((o.partition("=")[0], o) for o in file_overrides(path))
    for item in (o for o in items if _selected_part(o) is None):
        key = item.partition("=")[0]
        out[next((k for k in out if k.lstrip("+") == key.lstrip("+")), key)] = item
    return [o for o in out.values() if not o.startswith("name=")]


def part_overrides(part: dict, folder: Path) -> list[str] | None:
    """The part's overrides: those its run was launched with (``.hydra/overrides.yaml``, written by
    Hydra), else the job its study's multirun gives it (``+<sweep>_part=<job>``), each part file
    expanded (:func:`expanded_overrides`); None where neither exists. The job's ``name`` (its folder)
    is left out."""
    launched = folder / ".hydra" / "overrides.yaml"
    group = f"{part.get('sweep')}_part"
    if launched.exists():
        items = [str(o) for o in OmegaConf.load(launched)]
    elif part_file(part.get("sweep", ""), part.get("job", "")).exists():
        items = [f"+{group}={part['job']}"]
    else:
        return None
    return [_shown_override(o, folder) for o in expanded_overrides(items)]


def part_folder(out: Path, name: str, part: dict) -> Path:
    """``out/<part>``, or for another multirun's part (where that does not exist) its own folder beside ``out``."""
    own = out / name
    return own if own.exists() or part["sweep"] == "study" else out.parent / part["sweep"] / part["job"]


def _override(overrides: list[str] | None, *keys: str):
    return next((o.split("=", 1)[1] for key in keys for o in overrides or () if o.startswith(f"{key}=")), None)


def _seeds(overrides: list[str] | None, folder: Path) -> int | None:
    """The number of seeds the overrides fix, else that of the run's resolved config, if any."""
    seeds = _override(overrides, "grid.seeds")
    if seeds:
        return len(seeds.strip("[]").split(","))
    resolved = folder / "config_resolved.yaml"
    return len(OmegaConf.load(resolved).grid.seeds) if resolved.exists() else None


def _about(name: str, part: dict, overrides: list[str] | None, folder: Path) -> str:
    """The part's description (its part file's), with what its config fixes: an ablation's number of
    target syncs, another multirun's number of seeds."""
    about = cli.about(part["sweep"], part["job"])
    slots = _override(overrides, "train.slots", "train.episodes")
    if name.startswith("ablation") and slots:
        period = int(_override(overrides, "agent.target_period_slots", "agent.target_period_episodes") or 1)
        about += f" ({int(slots) // period} target syncs over {slots} episodes)"
    seeds = _seeds(overrides, folder) if part["sweep"] != "study" else None
    return about + (f", {seeds} seeds" if seeds else "")


def resolved_parts(out: Path, spec: dict) -> dict[str, dict]:
    """Each part with its run's ``folder``, its ``overrides`` and its full ``about``."""
    out = Path(out)
    resolved = {}
    for name, part in spec.items():
        folder = part_folder(out, name, part)
        overrides = part_overrides(part, folder)
        about = _about(name, part, overrides, folder)
        resolved[name] = {**part, "folder": folder, "overrides": overrides, "about": about}
    return resolved
