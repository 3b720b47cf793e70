"""What every ``lce-jump`` subcommand shares: :class:`CLIError`, the model options
(``--set``, ``--state0``, ``--method``, ...) and the checks of paths and numbers."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Sequence

import numpy as np

from ..params import PARAM_NAMES, STATE_NAMES, BalloonParams
from ..report.common import json_default as _json_default  # noqa: F401 - the commands' JSON

__all__ = ["CLIError", "parse_sets", "params_from_args", "parse_state", "add_model_args",
           "check_writable", "check_positive", "check_plotting", "count_arg"]


class CLIError(Exception):
    """A user error on the command line: printed without a traceback, exit code 2."""


def parse_sets(items: Sequence[str] | None) -> dict[str, float]:
    """Parse ``NAME=VALUE`` pairs of model parameters (``--set I=0.47 --set C0=0.39``)."""
    out: dict[str, float] = {}
    for item in items or ():
        for part in item.split(","):
            if not part.strip():
                continue
            if "=" not in part:
                raise CLIError(f"--set expects NAME=VALUE, got {part!r}; names: {', '.join(PARAM_NAMES)}")
            name, value = (s.strip() for s in part.split("=", 1))
            if name not in PARAM_NAMES:
                raise CLIError(f"unknown parameter {name!r} in --set; valid names: {', '.join(PARAM_NAMES)}")
            try:
                out[name] = float(value)
            except ValueError:
                raise CLIError(f"--set {name}: {value!r} is not a number") from None
    return out


def params_from_args(args: argparse.Namespace) -> BalloonParams:
    """Build validated parameters from ``--set``; a bad value becomes a CLIError."""
    try:
        return BalloonParams(**parse_sets(getattr(args, "set", None)))
    except (TypeError, ValueError) as e:
        raise CLIError(str(e)) from None


def parse_state(text: str | None) -> np.ndarray | None:
    """Parse ``--state0 y,ydot,r,rdot,phi``."""
    if text is None:
        return None
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise CLIError(f"--state0 expects 5 comma-separated numbers {','.join(STATE_NAMES)}, got {text!r}") from None
    if len(vals) != 5:
        raise CLIError(f"--state0 expects 5 numbers {','.join(STATE_NAMES)}, got {len(vals)}")
    return np.array(vals)


def add_model_args(p: argparse.ArgumentParser) -> None:
    """The options every physics subcommand shares: parameters, initial state, integrator."""
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help=f"set a model parameter (repeatable; names: {', '.join(PARAM_NAMES)})")
    p.add_argument("--state0", metavar="y,ydot,r,rdot,phi",
                   help="initial state (default 1.5,0,1,0,0: the stress-free balloon at rest 0.5 above contact)")
    p.add_argument("--method", choices=("event", "rk4"), default="event",
                   help="event: converged DOP853 with located switches and contacts (default); rk4: the paper's fixed step")
    p.add_argument("--dt", type=float, default=1e-4, help="RK4 step (default 1e-4, the paper's)")
    p.add_argument("--rtol", type=float, default=None, help="event integrator tolerance (default 1e-10)")


def check_writable(path: str | None, option: str) -> None:
    """Raise :class:`CLIError` unless a file can be written at ``path`` (``None`` and ``"-"``,
    stdout, pass). Called before any computing, so a typo in ``-o`` costs nothing."""
    if path is None or path == "-":
        return
    p = Path(path)
    if p.is_dir():
        raise CLIError(f"{option} {path!r} is a folder; give a file name")
    parent = p.parent
    if not parent.is_dir():
        raise CLIError(f"{option} {path!r}: the folder {str(parent)!r} does not exist; create it "
                       f"or choose another path")
    existed = p.exists()
    try:
        with open(p, "a"):
            pass
    except OSError as e:
        raise CLIError(f"{option} {path!r} cannot be written ({e.strerror}); choose another "
                       f"path") from None
    if not existed:
        os.unlink(p)


def check_positive(value: float, option: str) -> float:
    """``value`` if it is a finite positive number, else :class:`CLIError` naming ``option``."""
    if not (math.isfinite(value) and value > 0):
        raise CLIError(f"{option} must be a finite positive number, got {value:g}")
    return value


def check_plotting(what: str, drop: bool = True) -> None:
    """Raise :class:`CLIError` unless matplotlib (the ``plot`` extra) can be imported; ``what``
    (an option, or a command with ``drop=False``) writes the figures. Called before computing,
    so a missing extra costs nothing."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise CLIError(f"{what} writes figures, which need matplotlib: pip install "
                       f"'lce_jump_env[plot]'" + (f", or drop {what}" if drop else "")) from None


def count_arg(text: str) -> int:
    """An argparse ``type`` for counts: a whole number, also in exponent form (``1e5``)."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not (math.isfinite(x) and x == int(x)):
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}")
    return int(x)
