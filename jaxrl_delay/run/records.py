"""The records a config needs, checked before anything is built or compiled.

Each missing record fails as one line naming its config key, the folders searched and where to get
the file (:mod:`jaxrl_delay.data`). Which records a config needs is its family's to say
(:attr:`jaxrl_delay.run.families.Family.check_records`).
"""

from __future__ import annotations

from pathlib import Path

from ..data import RecordNotFound, missing_message, searched_by_default, where_to_get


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
    compiled (its family's ``check_records``; a family that reads no record has none).

    Raises:
        RecordNotFound: the first record missing, as one line naming its key.
    """
    from .families import family_of  # the families import the experiments, which use check_file

    family = family_of(cfg)
    if family.check_records is not None:
        family.check_records(cfg)
