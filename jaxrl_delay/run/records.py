"""The records a config needs, checked before anything is built or compiled.

Each missing record fails as one line naming its config key, the folders searched and where to get
the file (:mod:`jaxrl_delay.data`).
"""

from __future__ import annotations

from pathlib import Path

from ..data import RecordNotFound, locate, missing_message, searched_by_default, where_to_get
from .config import is_building, is_structural


def check_file(key: str, source) -> None:
    """Raise :class:`RecordNotFound` naming ``key`` unless the record file ``source`` exists. A path
    in one of :func:`search_folders` (what ``${record:NAME}`` gives) reports every folder searched; a
    path the user named reports that path."""
    path = Path(str(source)).expanduser()
    if path.is_file():
        return
    if searched_by_default(path):
        raise RecordNotFound(f"{key}: {missing_message(path.name)}")
    raise RecordNotFound(f"{key}: the record file {path} does not exist (get it from {where_to_get(path.name)})")


def check_records(cfg) -> None:
    """Check that every record the typed config ``cfg`` needs exists, before anything is built or
    compiled: ``ground_motion.source`` (a file, not ``default`` or ``synthetic``), a structural
    run's ``eval.records`` and a building's ``env.records`` (looked up by file name, or in
    ``env.records_folder`` when it is set).

    Raises:
        RecordNotFound: the first record missing, as one line naming its key.
    """
    structural, building = is_structural(cfg), is_building(cfg)
    if not (structural or building):
        return
    if str(cfg.ground_motion.source).strip() not in ("default", "synthetic"):
        check_file("ground_motion.source", cfg.ground_motion.source)
    if structural:
        for i, source in enumerate(cfg.eval.records or ()):
            check_file(f"eval.records[{i}]", source)
        return
    from .lqg_reference import OTHER_RECORDS, RECORDS

    specs = {spec.label: spec for spec in RECORDS + OTHER_RECORDS}
    for label in cfg.env.records:
        if label in specs:  # an unknown label is the config check's to name
            try:
                locate(specs[label].filename, cfg.env.records_folder, label)
            except RecordNotFound as err:
                raise RecordNotFound(f"env.records: {err}") from None
