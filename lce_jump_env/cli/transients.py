"""``lce-jump transients``: the long-horizon ensembles on their own (the stage and its section
are :mod:`lce_jump_env.report.transients`)."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Sequence

from ..analysis.transients import LongSettings
from ..report.paper import PAPER_DIAGRAMS
from ..report.transients import DIAGRAMS, SHORT, run_stage, to_json, write_section
from .common import CLIError, _json_default, check_plotting, count_arg

__all__ = ["register", "cmd_transients", "check_size"]


def cmd_transients(args: argparse.Namespace) -> int:
    diagrams = () if args.diagrams.strip().lower() == "none" else tuple(
        x.strip() for x in args.diagrams.split(",") if x.strip())
    known = [f for f, *_ in PAPER_DIAGRAMS]
    bad = [f for f in diagrams if f not in known]
    if bad:
        raise CLIError(f"unknown diagram {', '.join(bad)}; the paper's: {', '.join(known)}")
    if not args.horizon > SHORT:
        raise CLIError(f"--horizon must exceed t = {SHORT:g}, got {args.horizon:g}")
    try:
        LongSettings(horizon=args.horizon, checkpoints=(SHORT, args.horizon))
    except ValueError as e:
        raise CLIError(f"--horizon: {e}") from None
    if args.starts < 1 or args.num < 2:
        raise CLIError("--starts must be >= 1 and --num >= 2")
    check_plotting("lce-jump transients", drop=False)
    check_size(args.horizon, args.starts, args.num, diagrams, args.rtol, args.no_limit)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    data = run_stage(out, horizon=args.horizon, starts=args.starts, eps=args.eps, num=args.num,
                     diagrams=diagrams, rtol=args.rtol, progress=not args.no_progress)
    lines: list[str] = []
    report = Path(args.report) if args.report else None
    base = report.parent if report else Path.cwd()

    def link(name: str) -> str:
        return os.path.relpath(out / name, base).replace(os.sep, "/")

    cmd = "lce-jump transients" + "".join(
        f" {flag} {val}" for flag, val, default in (
            ("--horizon", f"{args.horizon:g}", "50000"), ("--starts", str(args.starts), "32"),
            ("--num", str(args.num), "201"), ("--diagrams", args.diagrams, ",".join(DIAGRAMS)))
        if val != default)
    write_section(lines.append, data, link, command=cmd)
    text = "\n".join(lines) + "\n"
    if report:
        report.parent.mkdir(parents=True, exist_ok=True)
        report.write_text(text)
    else:
        sys.stdout.write(text)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(to_json(data), f, default=_json_default)
    print(f"lce-jump transients: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


def check_size(horizon: float, starts: int, num: int, diagrams: Sequence[str], rtol: float,
               no_limit: bool) -> None:
    """The estimate of :func:`~lce_jump_env.analysis.runs.estimate_sweep` for the stage, before
    anything is allocated: the example points' ensembles and one run per diagram value, each
    to the horizon, a window of events held per row and a regime kind per segment per run.
    Above the limits a :class:`CLIError` unless ``no_limit``; the estimate goes to stderr."""
    from ..analysis.runs import SweepSettings, SweepTooLarge, estimate_sweep
    from ..report.paper import PAPER_EXAMPLES

    long = LongSettings()
    n_runs = 2 * len(PAPER_EXAMPLES) * starts + len(diagrams) * num
    try:
        st = SweepSettings(t_end=horizon, transient=0.0, rtol=rtol, atol=rtol,
                           check_every=long.seg)
    except ValueError as e:
        raise CLIError(f"--horizon/--rtol: {e}") from None
    est = estimate_sweep(n_runs, max(128, starts), st, held=long.memory,
                         run_extra=8.0 * horizon / long.seg)
    what = (f"{2 * len(PAPER_EXAMPLES)} points x --starts {starts} + {len(diagrams)} "
            f"diagram(s) x --num {num} to --horizon {horizon:g}")
    if not no_limit:
        try:
            est.check(what, length="--horizon")
        except SweepTooLarge as e:
            raise CLIError(str(e)) from None
    print(f"  estimate: {what} is {est.describe()}", file=sys.stderr, flush=True)


def register(subparsers) -> None:
    """Add ``lce-jump transients`` to the ``lce-jump`` parser."""
    sp = subparsers.add_parser(
        "transients", help="long-horizon ensembles: how long the chaos lasts, verdicts at t = 50000",
        description="Run the paper's example points (32 starts each) and Figs. 7, 15, 23 (one "
                    "start per value) until every run has settled on a periodic orbit or "
                    "reached the horizon; report settle times, survival curves, escape rates "
                    "and the paper's statements at t = 5000 and at the horizon. About 160 "
                    "CPU seconds at the defaults (see the Speed section of docs/reproduction.md).")
    sp.add_argument("--horizon", type=float, default=50000.0, help="longest run (default 50000)")
    sp.add_argument("--starts", type=count_arg, default=32, help="starts per example point (default 32)")
    sp.add_argument("--eps", type=float, default=1e-9, help="perturbation of the starts (default 1e-9)")
    sp.add_argument("--num", type=count_arg, default=201, help="values per diagram (default 201)")
    sp.add_argument("--diagrams", default=",".join(DIAGRAMS),
                    help="diagrams to run to the horizon, e.g. 7,15,23 (default) or none")
    sp.add_argument("--rtol", type=float, default=1e-10, help="rtol = atol (default 1e-10)")
    sp.add_argument("-o", "--output", default="docs/figures", help="figure folder (default docs/figures)")
    sp.add_argument("--report", metavar="FILE.md", help="write the section there (default: stdout)")
    sp.add_argument("--json", metavar="OUT.json", help="write every run's settle time and regimes")
    sp.add_argument("--no-progress", action="store_true", help="no progress bars")
    sp.add_argument("--no-limit", action="store_true",
                    help="run even when the estimated memory or CPU time is above the limits "
                         "(4 GB, 2 CPU hours)")
    sp.set_defaults(func=cmd_transients)
