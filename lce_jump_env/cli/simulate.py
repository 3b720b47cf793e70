"""``lce-jump simulate``: one trajectory and a summary of its jumps."""

from __future__ import annotations

import argparse
import json
import sys

from ..simulate import MAX_EVENTS
from .common import (CLIError, _json_default, add_model_args, check_plotting, check_positive,
                     check_writable, params_from_args, parse_state)


def cmd_simulate(args: argparse.Namespace) -> int:
    from ..analysis import detect_period
    from ..simulate import EVENT_RTOL, SimulationError, simulate

    p = params_from_args(args)
    state0 = parse_state(args.state0)
    rtol = args.rtol if args.rtol is not None else EVENT_RTOL
    if args.transient < 0 or args.transient >= args.t_end:
        raise CLIError(f"--transient must be in [0, t_end), got {args.transient}")
    check_positive(args.period_tol, "--period-tol")
    check_writable(args.plot, "--plot")
    if args.plot:
        check_plotting("--plot")
    if not args.max_events >= 1:
        raise CLIError(f"--max-events must be >= 1 (inf for no limit), got {args.max_events:g}")
    from .. import physics as ph

    kernel = ph.rk4_integrate if args.method == "rk4" else ph.event_integrate
    first_call = not kernel.signatures  # this process has not compiled or loaded it yet
    try:
        tr = simulate(p, args.t_end, method=args.method, dt=args.dt, state0=state0, rtol=rtol,
                      atol=rtol, transient=args.transient, events_only=args.plot is None,
                      dt_out=args.dt_out, max_events=args.max_events)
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
        from ..analysis.plots import plot_time_history

        plot_time_history(tr, args.plot)
        if not args.json:
            print(f"  wrote {args.plot}")
    return 0


def register(sub) -> None:
    """Add ``lce-jump simulate`` to the ``lce-jump`` parser."""
    sp = sub.add_parser("simulate", help="simulate one trajectory and summarise its jumps")
    add_model_args(sp)
    sp.add_argument("--t-end", type=float, default=3000.0, help="final time (default 3000)")
    sp.add_argument("--transient", type=float, default=0.0, help="drop this initial time from the statistics and output")
    sp.add_argument("--dt-out", type=float, default=0.01, help="spacing of the plotted time history (default 0.01)")
    sp.add_argument("--period-tol", type=float, default=1e-6, help="tolerance of the period detection (default 1e-6)")
    sp.add_argument("--json", action="store_true", help="print JSON (apex_times, apex_heights, period, ...)")
    sp.add_argument("--plot", metavar="OUT.png", help="write a time-history plot")
    sp.add_argument("--max-events", type=float, default=MAX_EVENTS,
                    help=f"most events the run may keep, about 2 per time unit after the "
                         f"transient, 56 bytes each (default {MAX_EVENTS:.0e}; inf: no limit)")
    sp.set_defaults(func=cmd_simulate)
