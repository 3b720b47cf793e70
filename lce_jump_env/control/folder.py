"""Reading a model folder: its ``model.json``, and the error of a folder or config that cannot
be used."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["ConfigError", "read_model_json"]


class ConfigError(ValueError):
    """A config file, block or model folder that cannot be used (the message says why)."""


def read_model_json(folder: str | Path, script: str) -> tuple[Path, dict[str, Any]]:
    """``(path, contents)`` of the ``model.json`` of a ``script`` run or model folder; a
    ``FileNotFoundError`` says how to train one, a ``ValueError`` names broken JSON."""
    d = Path(folder)
    mj = d / "model.json"
    if not mj.is_file():
        raise FileNotFoundError(f"{mj} is missing: not an {script} model folder (train one "
                                f"with python -m {script} --out {d})")
    try:
        return mj, json.loads(mj.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{mj} is not valid JSON: {e}") from None
