"""The benchmark's cells as data: every cell's per-seed outcomes, in one file.

The file is JSON, gzip-compressed when its name ends in ``.gz`` (written without a time stamp,
keys sorted, so the same cells give the same bytes). The committed one,
:data:`CELLS_FILE`, lets ``python -m agents.benchmark --report`` rebuild the report from a fresh
clone in seconds, and ``python -m agents.compare`` pair any two of its cells.
"""

from __future__ import annotations

import gzip
import json
import os
from pathlib import Path
from typing import Any

__all__ = ["CELLS_FILE", "merge_cells", "read_cells", "write_cells"]

#: the committed cells (the default of ``--cache``)
CELLS_FILE = "docs/benchmark_cells.json.gz"


def read_cells(path: str | Path) -> Any:
    """The contents of a cells file (``ValueError`` if it is not readable JSON)."""
    path = Path(path)
    raw = path.read_bytes()
    try:
        text = gzip.decompress(raw).decode() if path.suffix == ".gz" else raw.decode()
        return json.loads(text)
    except (OSError, EOFError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path} is not a readable cells file ({e})") from None


def write_cells(path: str | Path, cells: dict[str, Any]) -> None:
    """Replace ``path`` whole with ``cells`` (strict JSON: NaN never reaches the file)."""
    path = Path(path)
    data = json.dumps(cells, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()
    if path.suffix == ".gz":
        data = gzip.compress(data, compresslevel=9, mtime=0)
    tmp = path.with_name(f".{path.name}.partial")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def merge_cells(into: dict[str, Any], other: dict[str, Any], name: str = "the other file"
                ) -> tuple[int, int]:
    """Add the cells (and tunings) of ``other`` that ``into`` lacks; ``(added, already there)``.

    A key names a cell's inputs (case, controller, condition, fingerprint), so the same key
    must hold the same outcomes: a key whose episodes differ between the two is a
    ``ValueError`` that names it (the wall time of a cell may differ). Both must be of the same
    cache version."""
    if into.get("version") != other.get("version"):
        raise ValueError(f"{name} is of cache version {other.get('version')!r}, expected "
                         f"{into.get('version')!r}")
    added = same = 0
    for key, value in other.items():
        if key == "version":
            continue
        if key not in into:
            into[key] = value
            added += 1
            continue
        a, b = into[key], value
        if isinstance(a, dict) and "episodes" in a:
            a, b = a["episodes"], b.get("episodes") if isinstance(b, dict) else b
        if a != b:
            raise ValueError(f"{name}: the cell {key} differs from the one already there "
                             "(the same inputs must give the same outcomes)")
        same += 1
    return added, same
