"""The old import paths of names that moved into :mod:`agents.lib`: each warns once per place
that uses it (``DeprecationWarning``) and returns the moved object itself; they go in the
release after next.

An old library module is a shim of two lines::

    from .lib.compat import moved
    __getattr__ = moved(__name__, "agents.lib.controllers")

and a script that also exported library names keeps them with
``__getattr__ = moved_names(__name__, {"MPCController": "agents.lib.mpc", ...})``.
"""

from __future__ import annotations

import importlib
import warnings
from typing import Any, Callable

__all__ = ["moved", "moved_names"]


def _warn(old: str, new: str, name: str) -> None:
    warnings.warn(f"{old}.{name} has moved to {new}.{name}; import it from there (the old path "
                  f"goes in the next release)", DeprecationWarning, stacklevel=3)


def moved(old: str, new: str, elsewhere: dict[str, str] | None = None) -> Callable[[str], Any]:
    """The module ``__getattr__`` of ``old``, a module whose contents are now ``new`` (the names
    in ``elsewhere``: in the module it gives them)."""

    def __getattr__(name: str) -> Any:
        if name.startswith("__") and name.endswith("__") and name != "__all__":
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        there = (elsewhere or {}).get(name, new)
        mod = importlib.import_module(there)
        try:
            value = getattr(mod, name)
        except AttributeError:
            raise AttributeError(f"module {old!r} has no attribute {name!r}") from None
        _warn(old, there, name)
        return value

    return __getattr__


def moved_names(old: str, names: dict[str, str]) -> Callable[[str], Any]:
    """The module ``__getattr__`` of the script ``old`` for its former library ``names``
    (name -> the module that has it now)."""

    def __getattr__(name: str) -> Any:
        if name not in names:
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(names[name]), name)
        _warn(old, names[name], name)
        return value

    return __getattr__
