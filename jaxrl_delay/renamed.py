"""Old public names kept for one release: each use warns and names the new one."""

from __future__ import annotations

import warnings


def warn_renamed(old: str, new: str, why: str, category: type[Warning] = DeprecationWarning, stacklevel: int = 3) -> None:
    """Warn that ``old`` is now ``new`` (``why``: the reason, in a few words) and goes next release."""
    warnings.warn(f"{old} is renamed {new} ({why}); {old} goes in the next release", category, stacklevel=stacklevel)


def module_getattr(module: str, namespace: dict, renamed: dict[str, str], why: str):
    """A module's ``__getattr__`` (PEP 562) that serves each old name of ``renamed`` as its new one
    from ``namespace`` (the module's ``globals()``), with :func:`warn_renamed`."""

    def __getattr__(name):
        if name in renamed:
            warn_renamed(f"{module}.{name}", f"{module}.{renamed[name]}", why)
            return namespace[renamed[name]]
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return __getattr__
