"""Small helpers the reports and the commands share: the templates' blocks, the JSON encoder of
numpy values and the load average."""

from __future__ import annotations

import os
import re
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

__all__ = ["template_blocks", "Template", "json_default", "load_average"]

_MARKER = re.compile(r"^<!-- @(\w+) -->$", re.MULTILINE)


@lru_cache(maxsize=None)
def template_blocks(name: str) -> dict[str, str]:
    """The blocks of the template ``name`` of ``lce_jump_env/report/templates`` (package data):
    block name -> text, the text between its marker line ``<!-- @name -->`` and the next one
    without the last newline (text before the first marker is a comment)."""
    text = resources.files(__package__).joinpath("templates", name).read_text()
    marks = list(_MARKER.finditer(text))
    out = {}
    for m, nxt in zip(marks, marks[1:] + [None]):
        body = text[m.end() + 1:nxt.start() if nxt else len(text)]
        out[m.group(1)] = body[:-1] if body.endswith("\n") else body
    return out


class Template:
    """The blocks of one template, rendered with ``str.format`` fields."""

    def __init__(self, name: str):
        self.name = name

    @property
    def blocks(self) -> dict[str, str]:
        return template_blocks(self.name)

    def render(self, block: str, **fields: Any) -> str:
        """Block ``block`` with ``fields`` filled in."""
        return self.blocks[block].format(**fields)

    def opt(self, cond: Any, block: str, **fields: Any) -> str:
        """:meth:`render` if ``cond``, else the empty string."""
        return self.render(block, **fields) if cond else ""


def json_default(o: Any) -> Any:
    """``json.dump(..., default=json_default)``: numpy arrays and scalars as lists and numbers."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(type(o).__name__)


def load_average() -> float:
    """The 1-minute load average (NaN where the system has none)."""
    try:
        return os.getloadavg()[0]
    except OSError:  # pragma: no cover
        return float("nan")
