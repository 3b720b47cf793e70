"""The ``lce-jump`` command line.

Subcommands live in modules that define ``register(subparsers)``; each registered parser sets
``func`` to the function that runs it. This module holds ``simulate``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .params import PARAM_NAMES, STATE_NAMES, BalloonParams

# Modules contributing subcommands (each defines register(subparsers)).
_SUBCOMMAND_MODULES = ("lce_jump_env.bench", "lce_jump_env.analysis_cli",
                       "lce_jump_env.transients_report")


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


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(type(o).__name__)


def cmd_simulate(args: argparse.Namespace) -> int:
    from .analysis import detect_period
    from .simulate import EVENT_RTOL, simulate

    from .simulate import SimulationError

    p = params_from_args(args)
    state0 = parse_state(args.state0)
    rtol = args.rtol if args.rtol is not None else EVENT_RTOL
    if args.transient < 0 or args.transient >= args.t_end:
        raise CLIError(f"--transient must be in [0, t_end), got {args.transient}")
    check_positive(args.period_tol, "--period-tol")
    check_writable(args.plot, "--plot")
    from . import physics as ph

    kernel = ph.rk4_integrate if args.method == "rk4" else ph.event_integrate
    first_call = not kernel.signatures  # this process has not compiled or loaded it yet
    try:
        tr = simulate(p, args.t_end, method=args.method, dt=args.dt, state0=state0, rtol=rtol,
                      atol=rtol, transient=args.transient, events_only=args.plot is None,
                      dt_out=args.dt_out)
    except (ValueError, SimulationError) as e:
        raise CLIError(str(e)) from None
    h = tr.apex_heights
    period = detect_period(h, max_period=32, rtol=args.period_tol, atol=args.period_tol) if h.size else None
    if args.json:
        json.dump(dict(params=p._asdict(), method=tr.method, settings=tr.settings,
                       state0=tr.state0, t_end=tr.t_end, transient=tr.transient,
                       apex_times=tr.apex_times, apex_heights=h, period=period,
                       final_state=tr.final_state, n_steps=tr.n_steps, wall_time=tr.wall_time),
                  sys.stdout, default=_json_default)
        sys.stdout.write("\n")
    else:
        print(f"lce-jump simulate: {tr.method}, t = {tr.t0:g}..{tr.t_end:g} "
              f"(statistics after t = {tr.t0 + tr.transient:g}), {tr.n_steps} steps, {tr.wall_time:.3g} s"
              + (" (including the kernels' one-time compile, or their load from numba's cache)"
                 if first_call else ""))
        print("  params: " + ", ".join(f"{k}={v:g}" for k, v in p._asdict().items()))
        if h.size == 0:
            print("  no jumps (the balloon never left the substrate after the transient)")
        else:
            print(f"  {h.size} apexes: mean {h.mean():.4f}, min {h.min():.4f}, max {h.max():.4f}")
            print("  last apex heights: " + " ".join(f"{v:.5f}" for v in h[-8:]))
            if period is None:
                print("  no period (up to 32) in the apex heights: chaotic or still transient")
            else:
                print(f"  period {period}: apex heights " + " ".join(f"{v:.5f}" for v in h[-period:]))
    if args.plot:
        from .plots import plot_time_history

        plot_time_history(tr, args.plot)
        if not args.json:
            print(f"  wrote {args.plot}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lce-jump",
        description="Simulate and analyse the light-driven self-jumping LCE balloon (Sun et al., Polymers 2023).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sp = sub.add_parser("simulate", help="simulate one trajectory and summarise its jumps")
    add_model_args(sp)
    sp.add_argument("--t-end", type=float, default=3000.0, help="final time (default 3000)")
    sp.add_argument("--transient", type=float, default=0.0, help="drop this initial time from the statistics and output")
    sp.add_argument("--dt-out", type=float, default=0.01, help="spacing of the plotted time history (default 0.01)")
    sp.add_argument("--period-tol", type=float, default=1e-6, help="tolerance of the period detection (default 1e-6)")
    sp.add_argument("--json", action="store_true", help="print JSON (apex_times, apex_heights, period, ...)")
    sp.add_argument("--plot", metavar="OUT.png", help="write a time-history plot")
    sp.set_defaults(func=cmd_simulate)
    for name in _SUBCOMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except CLIError as e:
        print(f"lce-jump {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"lce-jump {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
