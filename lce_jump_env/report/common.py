"""Small helpers the reports and the commands share: the JSON encoder of numpy values and the
load average."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

__all__ = ["json_default", "load_average"]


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
