"""Frozen settings dataclasses (``FVIConfig``, ``DistillConfig``) read back from their JSON."""

from __future__ import annotations

import json
from dataclasses import MISSING, asdict, fields
from pathlib import Path
from typing import Any, Mapping, TypeVar

__all__ = ["settings_from_dict", "check_same_run"]

T = TypeVar("T")


def settings_from_dict(cls: type[T], d: Mapping[str, Any]) -> T:
    """``cls(**d)``, or a ``ValueError`` naming the keys ``cls`` does not have; lists (as JSON
    writes tuples) become tuples where the field's default is a tuple."""
    fs = {f.name: f for f in fields(cls)}
    bad = sorted(set(d) - set(fs))
    if bad:
        raise ValueError(f"unknown {cls.__name__} keys {bad}; valid: {sorted(fs)}")
    kw = dict(d)
    for k, v in kw.items():
        if isinstance(v, list) and fs[k].default is not MISSING and isinstance(fs[k].default, tuple):
            kw[k] = tuple(v)
    return cls(**kw)


def check_same_run(cfg: Any, cpath: Path, out: Path, free: tuple[str, ...] = ("rounds",)) -> None:
    """Raise a ``ValueError`` when the run folder ``out`` was started with settings other than
    ``cfg`` (its ``config.json`` at ``cpath``), apart from the fields ``free``, which a rerun may
    change to continue the run."""
    if not cpath.is_file():
        return
    old = settings_from_dict(type(cfg), json.loads(cpath.read_text()))
    if {k: v for k, v in asdict(old).items() if k not in free} != \
            {k: v for k, v in asdict(cfg).items() if k not in free}:
        raise ValueError(f"{out} holds a run with other settings ({cpath}); use another "
                         "--out or the same settings")
