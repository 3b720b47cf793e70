"""``lce-jump`` subcommands of the analysis layer: bifurcation, energy, chaos, basin and
regime-map (``reproduce`` is in :mod:`.reproduce`).

Long commands show a progress bar, keep a per-value cache of finished results (default under
``$XDG_CACHE_HOME/lce_jump_env``; ``--no-cache`` turns it off) and continue from it with
``--resume``; Ctrl-C writes what is finished before exiting.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..params import PARAM_NAMES
from .common import (CLIError, _json_default, add_model_args, check_plotting, check_writable,
                     count_arg, params_from_args, parse_state)

__all__ = ["register", "default_cache_dir", "add_ray_arg", "ray_for"]


def default_cache_dir() -> Path:
    """Where sweeps keep their per-value results: ``$XDG_CACHE_HOME/lce_jump_env`` (default
    ``~/.cache/lce_jump_env``)."""
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(root) / "lce_jump_env"


# --------------------------------------------------------------------------------------------
# Shared argument handling
# --------------------------------------------------------------------------------------------
def _add_sweep_args(p: argparse.ArgumentParser, t_end: float, transient: float) -> None:
    p.add_argument("--t-end", type=float, default=t_end, help=f"length of each run (default {t_end:g})")
    p.add_argument("--transient", type=float, default=transient,
                   help=f"time dropped before classifying (default {transient:g})")
    p.add_argument("--period-tol", type=float, default=None,
                   help="tolerance of the period test on the Poincare section (default 1e-6)")
    p.add_argument("--cache", metavar="DIR", default=None,
                   help="folder of the per-value result cache (default: the user cache folder)")
    p.add_argument("--no-cache", action="store_true", help="keep no cache on disk")
    p.add_argument("--resume", action="store_true",
                   help="reuse finished values from the cache (after an interruption)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--allow-failures", action="store_true",
                   help="exit 0 even when some integrations failed (they are reported as 'failed')")
    p.add_argument("--no-limit", action="store_true",
                   help="run even when the estimated memory or CPU time is above the limits "
                        "(4 GB, 2 CPU hours)")
    add_ray_arg(p)


#: sweeps estimated to take longer than this (CPU seconds) print their estimate first
_SAY_ESTIMATE = 60.0


def _check_size(args: argparse.Namespace, what: str, runs: float, block_rows: float,
                st) -> None:
    """Estimate the sweep (:func:`~lce_jump_env.analysis.runs.estimate_sweep`) before anything
    is allocated: refuse it above the limits unless ``--no-limit``, print a long one's
    estimate on stderr."""
    from ..analysis.runs import SweepTooLarge, estimate_sweep

    est = estimate_sweep(runs, block_rows, st)
    if not args.no_limit:
        try:
            est.check(what)
        except SweepTooLarge as e:
            raise CLIError(str(e)) from None
    if est.over_limit or est.cpu_seconds > _SAY_ESTIMATE:
        print(f"  estimate: {what} is {est.describe()}", file=sys.stderr, flush=True)


def add_ray_arg(p: argparse.ArgumentParser) -> None:
    """``--ray ADDRESS``: the sweep's chunks as Ray tasks (``local``: a Ray started for the run)."""
    p.add_argument("--ray", metavar="ADDRESS", default=None,
                   help="run the chunks of rows as Ray tasks on the cluster at ADDRESS (its head's "
                        "host:port, ray://host:port, or 'local' for a Ray started for this run); "
                        "results equal the local run's bit for bit (default: $LCE_RAY_ADDRESS, "
                        "else here; needs pip install -e '.[ray]')")


@contextlib.contextmanager
def ray_for(args: argparse.Namespace):
    """The executor of ``--ray`` / ``$LCE_RAY_ADDRESS`` for the block (local without either); a
    missing Ray or an unreachable cluster becomes a :class:`CLIError`."""
    from ..distributed import DistributedError, maybe_ray, ray_address

    address = ray_address(getattr(args, "ray", None))
    try:
        with maybe_ray(address) as ex:
            if address is not None:
                print(f"  on Ray ({address}): {ex.cpus} CPU(s), chunks of rows as tasks",
                      file=sys.stderr, flush=True)
            yield ex
    except DistributedError as e:
        raise CLIError(str(e)) from None


#: exit code of a sweep that finished but had failed integrations (without --allow-failures)
EXIT_FAILED_RUNS = 3


def _failure_exit(regimes: list, args: argparse.Namespace) -> int:
    """Report the failed runs among ``regimes`` (if any) on stderr; the exit code to return."""
    failed = [r for r in regimes if r.kind == "failed"]
    if not failed:
        return 0
    notes: dict[str, int] = {}
    for r in failed:
        notes[r.note or "failed"] = notes.get(r.note or "failed", 0) + 1
    why = "; ".join(f"{n} x {note}" for note, n in sorted(notes.items(), key=lambda x: -x[1]))
    allowed = getattr(args, "allow_failures", False)
    print(f"  {len(failed)} of {len(regimes)} run(s) FAILED ({why}). A failed integration is no "
          f"attractor and is reported as 'failed'; check the parameters and the starts"
          + ("." if allowed else ", or pass --allow-failures to accept them (exit 0)."),
          file=sys.stderr)
    return 0 if allowed else EXIT_FAILED_RUNS


def _settings(args: argparse.Namespace, keep: int = 200):
    from ..analysis import PERIOD_TOL
    from ..simulate import EVENT_RTOL
    from ..analysis.sweeps import SweepSettings

    if getattr(args, "method", "event") != "event":
        raise CLIError("sweeps run on the event integrator only (--method event)")
    rtol = args.rtol if args.rtol is not None else EVENT_RTOL
    tol = args.period_tol if args.period_tol is not None else PERIOD_TOL
    if not (math.isfinite(args.t_end) and args.t_end > 0):
        raise CLIError(f"--t-end must be a positive number, got {args.t_end}")
    if not (0 <= args.transient < args.t_end):
        raise CLIError(f"--transient must be in [0, t_end = {args.t_end:g}), got {args.transient}")
    if not rtol > 0:
        raise CLIError(f"--rtol must be positive, got {rtol}")
    if not tol > 0:
        raise CLIError(f"--period-tol must be positive, got {tol}")
    try:
        return SweepSettings(t_end=args.t_end, transient=args.transient, rtol=rtol, atol=rtol,
                             tol=tol, keep=keep)
    except ValueError as e:
        raise CLIError(str(e)) from None


def _cache_dir(args: argparse.Namespace) -> Path | None:
    if args.no_cache:
        if args.resume:
            raise CLIError("--resume needs the cache; drop --no-cache")
        return None
    return Path(args.cache) if args.cache else default_cache_dir()


def _write_json(path: str, data: Any) -> None:
    if path == "-":
        json.dump(data, sys.stdout, default=_json_default)
        sys.stdout.write("\n")
        return
    with open(path, "w") as f:
        json.dump(data, f, default=_json_default)


def _interrupted_note(done: int, total: int, what: str = "values") -> None:
    print(f"  interrupted after {done} of {total} {what}; what was finished is written and "
          "cached: run the same command with --resume to continue", file=sys.stderr)


# --------------------------------------------------------------------------------------------
# bifurcation
# --------------------------------------------------------------------------------------------
def cmd_bifurcation(args: argparse.Namespace) -> int:
    from ..analysis.plots import plot_bifurcation
    from ..analysis.sweeps import bifurcation

    if args.param not in PARAM_NAMES:
        raise CLIError(f"unknown parameter {args.param!r}; valid names: {', '.join(PARAM_NAMES)}")
    if not (math.isfinite(args.start) and math.isfinite(args.stop)) or args.start >= args.stop:
        raise CLIError(f"need --start < --stop, got start={args.start:g}, stop={args.stop:g}")
    if args.num < 1:
        raise CLIError(f"--num must be >= 1, got {args.num}")
    if args.starts < 1:
        raise CLIError(f"--starts must be >= 1, got {args.starts}")
    if not args.eps >= 0:
        raise CLIError(f"--eps must be >= 0, got {args.eps}")
    if args.points < 1:
        raise CLIError(f"--points must be >= 1, got {args.points}")
    base = params_from_args(args)
    st = _settings(args, keep=max(args.points, 1))
    _check_size(args, f"--num {args.num} x --starts {args.starts}", args.num * args.starts,
                args.starts if args.continuation else max(1, 64 // args.starts) * args.starts,
                st)
    if args.output:
        check_plotting("-o/--output")
    values = np.linspace(args.start, args.stop, args.num)
    if args.reverse:
        values = values[::-1]
    try:
        base.replace(**{args.param: float(values[0])})
        base.replace(**{args.param: float(values[-1])})
    except (TypeError, ValueError) as e:
        raise CLIError(str(e)) from None
    state0 = parse_state(args.state0)
    check_writable(args.output, "-o/--output")
    check_writable(args.json, "--json")
    t0 = time.perf_counter()
    try:
        with ray_for(args):
            res = bifurcation(args.param, values, base=base, starts=args.starts, eps=args.eps,
                              seed=args.seed, state0=state0, continuation=args.continuation,
                              settings=st, cache_dir=_cache_dir(args), resume=args.resume,
                              progress=not args.no_progress)
    except ValueError as e:
        raise CLIError(str(e)) from None
    wall = time.perf_counter() - t0
    kinds = res.kinds()
    n_runs = kinds.size
    print(f"lce-jump bifurcation: {args.param} = {args.start:g}..{args.stop:g}, "
          f"{res.values.size} value(s) x {args.starts} start(s)"
          f"{' (continuation)' if args.continuation else ''}: {wall:.2f} s"
          f"{f' ({res.n_cached} values from the cache)' if res.n_cached else ''}")
    print(f"  {st.describe()}")
    if n_runs:
        labels = res.labels().ravel().tolist()
        counts = sorted(((labels.count(lab), lab) for lab in set(labels)), reverse=True)
        print("  regimes over all runs: " + ", ".join(f"{lab} {c / n_runs:.1%}" for c, lab in counts))
    if args.output:
        plot_bifurcation(res, args.output, quantity=args.quantity, points=args.points,
                         title=f"bifurcation diagram: {args.param}")
        print(f"  wrote {args.output}")
    if args.json:
        data = res.to_json()
        data["wall_time"] = wall
        _write_json(args.json, data)
        if args.json != "-":
            print(f"  wrote {args.json}")
    if res.interrupted:
        _interrupted_note(res.values.size, values.size)
        return 130
    return _failure_exit([r.regime for row in res.runs for r in row], args)


# --------------------------------------------------------------------------------------------
# energy
# --------------------------------------------------------------------------------------------
#: most samples of the ``energy`` window (all held in memory: 56 bytes each)
MAX_ENERGY_SAMPLES = 1e7


def cmd_energy(args: argparse.Namespace) -> int:
    from ..analysis import cycle_work, work_balance
    from ..simulate import EVENT_RTOL

    p = params_from_args(args)
    state0 = parse_state(args.state0)
    if args.method != "event":
        raise CLIError("energy runs on the event integrator only (--method event)")
    t1, t2 = args.window
    if not (math.isfinite(t1) and math.isfinite(t2) and 0 <= t1 < t2):
        raise CLIError(f"--window needs 0 <= T1 < T2, got {t1:g} {t2:g}")

    if not args.sample_dt > 0 or args.sample_dt > (t2 - t1) / 10:
        raise CLIError(f"--sample-dt must be in (0, (T2-T1)/10], got {args.sample_dt:g}")
    if (t2 - t1) / args.sample_dt > MAX_ENERGY_SAMPLES:
        raise CLIError(f"--window {t1:g} {t2:g} with --sample-dt {args.sample_dt:g} needs "
                       f"{(t2 - t1) / args.sample_dt:.3g} samples, more than the "
                       f"{MAX_ENERGY_SAMPLES:.0e} held in memory: choose a shorter window or a "
                       f"larger --sample-dt")
    if args.t_settle <= 0:
        raise CLIError(f"--t-settle must be positive, got {args.t_settle:g}")
    rtol = args.rtol if args.rtol is not None else EVENT_RTOL
    from ..simulate import SimulationError

    try:
        wb, tr = work_balance(p, (t1, t2), state0=state0, dt=args.sample_dt, rtol=rtol, atol=rtol,
                              return_samples=True)
        reg, cyc = cycle_work(p, tr.final_state, t_settle=args.t_settle, t_record=1000.0,
                              dt=args.sample_dt, rtol=rtol, atol=rtol)
    except (ValueError, SimulationError) as e:
        raise CLIError(str(e)) from None
    out = dict(params=p._asdict(), state0=state0, rtol=rtol, window=[t1, t2],
               **wb.to_dict(),
               orbit=dict(regime=reg.to_dict(),
                          settle=f"continued {args.t_settle:g} from the window's end",
                          cycle=None if cyc is None else cyc.to_dict()))
    if args.json:
        json.dump(out, sys.stdout, default=_json_default)
        sys.stdout.write("\n")
        return 0
    print(f"lce-jump energy: t = {t1:g}..{t2:g} ({p.I=:g}, DOP853 rtol = {rtol:g}, "
          f"sampled every {args.sample_dt:g})")
    print(f"  Hertz contact force: net work {wb.hertz_work:+.4f} "
          f"(compression {wb.hertz_compression:+.4f}, restitution {wb.hertz_restitution:+.4f}), "
          f"{wb.n_contacts} contact(s)")
    print(f"  air damping: work -{wb.damping_work:.4f}")
    print(f"  change of mechanical energy {wb.delta_energy:+.4f} (quadrature residual {wb.residual:.1e})")
    print(f"  orbit reached (after {args.t_settle:g} more): {reg.label}")
    if cyc is not None:
        print(f"  per cycle ({reg.cycle_time:.4f} time units, {reg.period} beats): Hertz "
              f"{cyc.hertz_work:.4f}, damping {cyc.damping_work:.4f}")
    return 0


# --------------------------------------------------------------------------------------------
# chaos: regime, conditional Lyapunov exponent and 0-1 test at one parameter set
# --------------------------------------------------------------------------------------------
def cmd_chaos(args: argparse.Namespace) -> int:
    from ..analysis import (apex_sequence, classify_trajectory, conditional_lyapunov,
                           zero_one_test)
    from ..simulate import simulate
    from ..analysis.sweeps import ensemble

    p = params_from_args(args)
    st = _settings(args)
    state0 = parse_state(args.state0)
    if args.starts < 1:
        raise CLIError(f"--starts must be >= 1, got {args.starts}")
    if not (math.isfinite(args.eps) and args.eps >= 0):
        raise CLIError(f"--eps must be a finite number >= 0 (the size of the start "
                       f"perturbations), got {args.eps:g}")
    # the run from the start, the Lyapunov pair, and the ensemble (one block)
    _check_size(args, f"--starts {args.starts}", args.starts + 3, args.starts, st)
    from ..simulate import SimulationError

    try:
        tr = simulate(p, st.t_end, state0=state0, events_only=True, transient=st.transient,
                      rtol=st.rtol, atol=st.atol)
    except (ValueError, SimulationError) as e:
        raise CLIError(str(e)) from None
    reg = classify_trajectory(tr, tol=st.tol)
    h = apex_sequence(tr)
    K = zero_one_test(h) if h.size >= 50 else float("nan")
    lam = conditional_lyapunov(p, state0, t_end=st.t_end, transient=st.transient,
                               rtol=st.rtol, atol=st.atol)
    out: dict[str, Any] = dict(params=p._asdict(), settings=st.describe(), regime=reg.to_dict(),
                               zero_one_K=K, lyapunov=lam.to_dict())
    regimes = [reg]
    if args.starts > 1:
        with ray_for(args):
            ens = ensemble(p, starts=args.starts, eps=args.eps, state0=state0, settings=st)
        out["ensemble"] = [dict(attractor=n, fraction=f) for n, f, r in ens.fractions()
                           if r.kind != "failed"]
        out["failed"] = [dict(note=r.note, fraction=f) for _, f, r in ens.fractions()
                         if r.kind == "failed"]
        regimes = [reg] + [r.regime for r in ens.runs[1:]]
    if args.json:
        json.dump(out, sys.stdout, default=_json_default)
        sys.stdout.write("\n")
        return _failure_exit(regimes, args)
    print(f"lce-jump chaos: {st.describe()}")
    print(f"  regime from the start: {reg.label}")
    print(f"  0-1 test on {h.size} apex heights: K = {K:.3f}")
    print(f"  conditional Lyapunov exponent of the height: {lam.exponent:+.4f} +- {lam.stderr:.4f}")
    if args.starts > 1:
        print(f"  {args.starts} starts perturbed by {args.eps:g}:")
        for d in out["ensemble"]:
            print(f"    {d['fraction']:6.1%}  {d['attractor']}")
        for d in out["failed"]:
            print(f"    {d['fraction']:6.1%}  failed, not an attractor ({d['note']})")
    return _failure_exit(regimes, args)


# --------------------------------------------------------------------------------------------
# basin and regime-map
# --------------------------------------------------------------------------------------------
def _grid_arg(text: list[str], name: str) -> tuple[float, float, int]:
    """``START STOP NUM`` checked, not yet allocated (``np.linspace(*grid)`` after the size
    check)."""
    try:
        a, b, n = float(text[0]), float(text[1]), count_arg(text[2])
    except (ValueError, IndexError, argparse.ArgumentTypeError):
        raise CLIError(f"{name} expects START STOP NUM, got {' '.join(text)}") from None
    if not (math.isfinite(a) and math.isfinite(b)) or not a < b or n < 1:
        raise CLIError(f"{name}: need finite START < STOP and NUM >= 1, got {a:g} {b:g} {n}")
    return a, b, n


def cmd_basin(args: argparse.Namespace) -> int:
    from ..analysis.plots import plot_basin
    from ..analysis.sweeps import basin_map

    p = params_from_args(args)
    st = _settings(args, keep=20)
    gy = _grid_arg(args.y0, "--y0")
    gr = _grid_arg(args.r0, "--r0")
    if gr[0] <= 0:
        raise CLIError("--r0 must stay positive")
    check_writable(args.output, "-o/--output")
    check_writable(args.json, "--json")
    _check_size(args, f"a --y0/--r0 grid of {gy[2]} x {gr[2]} starts", gy[2] * gr[2],
                max(1, 64 // gr[2]) * gr[2], st)
    if args.output:
        check_plotting("-o/--output")
    y0, r0 = np.linspace(*gy), np.linspace(*gr)
    t0 = time.perf_counter()
    cache = _cache_dir(args)
    with ray_for(args):
        res = basin_map(p, y0, r0, settings=st, cache_dir=cache, resume=args.resume,
                        progress=not args.no_progress)
    print(f"lce-jump basin: {y0.size} x {r0.size} starts in {time.perf_counter() - t0:.2f} s; "
          f"{st.describe()}")
    n = max(1, int(np.sum(res.which >= 0)))
    for i in res.catalogue.ordered():
        reg = res.catalogue.regimes[i]
        tail = f" (not an attractor: {reg.note})" if reg.kind == "failed" else ""
        print(f"  {res.catalogue.counts[i] / n:6.1%}  {res.catalogue.name(i)}{tail}")
    if args.output:
        plot_basin(res, args.output, title="basins of attraction")
        print(f"  wrote {args.output}")
    if args.json:
        _write_json(args.json, dict(params=p._asdict(), y0=y0, r0=r0, which=res.which,
                                    attractors=[dict(name=res.catalogue.name(i),
                                                     count=res.catalogue.counts[i],
                                                     regime=res.catalogue.regimes[i].to_dict())
                                                for i in range(len(res.catalogue.regimes))]))
    if res.interrupted:
        _interrupted_note(int(np.sum(np.all(res.which >= 0, axis=1))), y0.size, "rows")
        return 130
    return _failure_exit([res.catalogue.regimes[i] for i in res.which.ravel() if i >= 0], args)


def cmd_regime_map(args: argparse.Namespace) -> int:
    from ..analysis.plots import plot_regime_map
    from ..analysis.sweeps import regime_map

    base = params_from_args(args)
    st = _settings(args, keep=20)
    for nm in (args.x[0], args.y[0]):
        if nm not in PARAM_NAMES:
            raise CLIError(f"unknown parameter {nm!r}; valid names: {', '.join(PARAM_NAMES)}")
    if args.x[0] == args.y[0]:
        raise CLIError("--x and --y must name different parameters")
    gx = _grid_arg(args.x[1:], "--x")
    gy = _grid_arg(args.y[1:], "--y")
    try:
        for nm, v in ((args.x[0], gx[0]), (args.x[0], gx[1]), (args.y[0], gy[0]),
                      (args.y[0], gy[1])):
            base.replace(**{nm: float(v)})
    except (TypeError, ValueError) as e:
        raise CLIError(str(e)) from None
    check_writable(args.output, "-o/--output")
    check_writable(args.json, "--json")
    if args.starts < 1:
        raise CLIError(f"--starts must be >= 1, got {args.starts}")
    n_row = gx[2] * args.starts
    _check_size(args, f"a --x/--y grid of {gx[2]} x {gy[2]} cells x {args.starts} start(s)",
                gy[2] * n_row, max(1, 64 // n_row) * n_row, st)
    if args.output:
        check_plotting("-o/--output")
    xs, ys = np.linspace(*gx), np.linspace(*gy)
    t0 = time.perf_counter()
    state0 = parse_state(args.state0)
    cache = _cache_dir(args)
    with ray_for(args):
        try:
            res = regime_map(args.x[0], xs, args.y[0], ys, base=base, state0=state0, settings=st,
                             cache_dir=cache, resume=args.resume, progress=not args.no_progress,
                             starts=args.starts, eps=args.eps)
        except (TypeError, ValueError) as e:
            raise CLIError(f"--starts/--eps: {e}") from None
    print(f"lce-jump regime-map: {xs.size} x {ys.size} cells x {args.starts} start(s) in "
          f"{time.perf_counter() - t0:.2f} s; {st.describe()}")
    kinds = res.kind.ravel().tolist()
    for k in sorted(set(kinds)):
        print(f"  {kinds.count(k) / len(kinds):6.1%}  {k or 'not computed'}")
    if args.starts > 1:
        print(f"  {res.multistable.mean():6.1%}  multistable (the {args.starts} starts of the "
              f"cell end in regimes of different kind, period or jumps)")
    if args.output:
        plot_regime_map(res, args.output, title="regime map")
        print(f"  wrote {args.output}")
    if args.json:
        _write_json(args.json, dict(base=base._asdict(), x=args.x[0], xs=xs, y=args.y[0], ys=ys,
                                    kind=res.kind.tolist(), period=res.period,
                                    jumps=res.jumps, starts=args.starts,
                                    multistable=res.multistable.tolist(),
                                    labels=res.labels.tolist()))
    if res.interrupted:
        _interrupted_note(int(np.sum(np.all(res.kind != "", axis=1))), ys.size, "rows")
        return 130
    from ..analysis import Regime

    return _failure_exit([Regime(k, note="integration stopped or too few section points")
                          for k in res.kind.ravel() if k == "failed"]
                         + [Regime("periodic")] * int(np.sum(res.kind != "failed")), args)


def register(subparsers) -> None:
    """Add the analysis subcommands to the ``lce-jump`` parser."""
    sp = subparsers.add_parser(
        "bifurcation", help="bifurcation diagram over one parameter (both cores, cached, resumable)",
        description="Sweep one parameter; classify every run on the Poincare section at the "
                    "maxima of r; draw the apex heights (or section heights) of every run.")
    add_model_args(sp)
    sp.add_argument("--param", required=True, help=f"parameter to sweep ({', '.join(PARAM_NAMES)})")
    sp.add_argument("--start", type=float, required=True, help="first value")
    sp.add_argument("--stop", type=float, required=True, help="last value")
    sp.add_argument("--num", type=count_arg, default=201, help="number of values (default 201)")
    sp.add_argument("--reverse", action="store_true", help="sweep from --stop down to --start")
    sp.add_argument("--starts", type=count_arg, default=1,
                    help="runs per value: the start and starts-1 perturbations of y0 by --eps (default 1)")
    sp.add_argument("--eps", type=float, default=1e-9, help="size of the start perturbations (default 1e-9)")
    sp.add_argument("--seed", type=int, default=0, help="seed of the perturbations")
    sp.add_argument("--continuation", action="store_true",
                    help="carry each run's final state on to the next value (default: restart every value)")
    sp.add_argument("--quantity", choices=("apex", "section"), default="apex",
                    help="plot apex heights (default) or y at the maxima of r")
    sp.add_argument("--points", type=int, default=150, help="points per run in the plot and JSON (default 150)")
    sp.add_argument("-o", "--output", metavar="FIG.png", help="write the diagram")
    sp.add_argument("--json", metavar="OUT.json", help="write every run's regime and tails ('-' for stdout)")
    _add_sweep_args(sp, 5000.0, 3000.0)
    sp.set_defaults(func=cmd_bifurcation)

    sp = subparsers.add_parser(
        "energy", help="work of the Hertz force and of the air damping over a time window",
        description="Work of the Hertz contact force (net) and of the air damping (magnitude) "
                    "over a window, and over one cycle of the orbit the run then reaches.")
    add_model_args(sp)
    sp.add_argument("--window", type=float, nargs=2, metavar=("T1", "T2"), required=True,
                    help="time window, e.g. 4788 4802")
    sp.add_argument("--sample-dt", type=float, default=1e-4,
                    help="sampling step of the work integrals (default 1e-4)")
    sp.add_argument("--t-settle", type=float, default=2000.0,
                    help="time run on after the window before the orbit is classified (default 2000)")
    sp.add_argument("--json", action="store_true",
                    help="print JSON: hertz_work, damping_work (positive magnitudes), orbit, ...")
    sp.set_defaults(func=cmd_energy)

    sp = subparsers.add_parser(
        "chaos", help="regime, conditional Lyapunov exponent and 0-1 test at one parameter set")
    add_model_args(sp)
    sp.add_argument("--starts", type=count_arg, default=1, help="also classify an ensemble of this many starts")
    sp.add_argument("--eps", type=float, default=1e-9, help="perturbation of the ensemble's starts")
    sp.add_argument("--json", action="store_true", help="print JSON")
    _add_sweep_args(sp, 5000.0, 1000.0)
    sp.set_defaults(func=cmd_chaos)

    sp = subparsers.add_parser(
        "basin", help="basin-of-attraction map over initial (y0, r0)")
    add_model_args(sp)
    sp.add_argument("--y0", nargs=3, default=["1.2", "4.0", "48"], metavar=("A", "B", "N"),
                    help="initial heights (default 1.2 4.0 48)")
    sp.add_argument("--r0", nargs=3, default=["0.8", "1.6", "48"], metavar=("A", "B", "N"),
                    help="initial radii (default 0.8 1.6 48)")
    sp.add_argument("-o", "--output", metavar="FIG.png", help="write the map")
    sp.add_argument("--json", metavar="OUT.json", help="write the attractor index of every start")
    _add_sweep_args(sp, 4000.0, 2500.0)
    sp.set_defaults(func=cmd_basin)

    sp = subparsers.add_parser(
        "regime-map", help="two-parameter regime map (period, chaos, rest) in parallel")
    add_model_args(sp)
    sp.add_argument("--x", nargs=4, default=["I", "0.45", "0.55", "41"],
                    metavar=("NAME", "A", "B", "N"), help="x parameter grid (default I 0.45 0.55 41)")
    sp.add_argument("--y", nargs=4, default=["C0", "0.35", "0.45", "41"],
                    metavar=("NAME", "A", "B", "N"), help="y parameter grid (default C0 0.35 0.45 41)")
    sp.add_argument("-o", "--output", metavar="FIG.png", help="write the map")
    sp.add_argument("--json", metavar="OUT.json", help="write the grid of regimes")
    sp.add_argument("--starts", type=count_arg, default=1,
                    help="starts per cell: state0 and N-1 perturbed by --eps in y; cells whose "
                         "starts disagree are reported multistable (default 1)")
    sp.add_argument("--eps", type=float, default=1e-9, help="perturbation of the extra starts")
    _add_sweep_args(sp, 4000.0, 2500.0)
    sp.set_defaults(func=cmd_regime_map)
