"""Frozen settings dataclasses (``FVIConfig``, ``DistillConfig``) read back from their JSON."""

from __future__ import annotations

from dataclasses import MISSING, fields
from typing import Any, Mapping, TypeVar

__all__ = ["settings_from_dict"]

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
