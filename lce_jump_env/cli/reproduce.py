"""``lce-jump reproduce``: every figure of the paper and the report ``docs/reproduction.md``
(the stages and the report are :mod:`lce_jump_env.report`)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..report.reproduction import QUICK, ReproduceConfig, _Reproduction
from .common import check_plotting
from .sweeps import _cache_dir, add_ray_arg, ray_for

__all__ = ["register", "cmd_reproduce"]


def cmd_reproduce(args: argparse.Namespace) -> int:
    check_plotting("lce-jump reproduce", drop=False)
    cfg = QUICK if args.quick else ReproduceConfig()
    if args.transients:
        from ..report.transients import DIAGRAMS
        from .transients import check_size

        check_size(args.horizon, cfg.starts, cfg.num, DIAGRAMS, cfg.rtol, args.no_limit)
    out = Path(args.output)
    if args.report:
        report = Path(args.report)
    elif out == Path("docs/figures"):
        report = Path("docs/reproduction.md")
    else:
        report = out / "reproduction.md"
    out.mkdir(parents=True, exist_ok=True)
    cache = _cache_dir(args)
    rep = _Reproduction(cfg, out, report, cache, args.resume, not args.no_progress, args.bench)
    print(f"lce-jump reproduce: figures to {out}, report to {report}"
          f"{'' if cache is None else ', cache ' + str(cache)}")
    t0 = time.perf_counter()
    try:
        with ray_for(args):
            with rep._stage("examples: Figs. 3, 6, 8, ..., 26 (ensembles, both tolerances, Lyapunov)"):
                rep.run_examples()
            with rep._stage("energy balance: Figs. 4-5 and every orbit at I = 0.47"):
                rep.run_energy()
            with rep._stage("bifurcation diagrams: Figs. 7, 9, ..., 27 (+ tolerance check, ensemble, continuation)"):
                rep.run_diagrams()
            with rep._stage("beyond the paper: basin map, regime map, chaos measures along Fig. 7"):
                rep.run_beyond()
            if cfg.rk4:
                with rep._stage("the paper's RK4 at h = 1e-4"):
                    rep.run_rk4()
            if args.transients:
                from ..report.transients import run_stage

                with rep._stage(f"long horizon: every example point and Figs. 7, 15, 23 to "
                                f"t = {args.horizon:g} (--transients)"):
                    rep.transients = run_stage(
                        out, horizon=args.horizon, starts=cfg.starts, eps=cfg.eps, num=cfg.num,
                        rtol=cfg.rtol, progress=not args.no_progress)
                    rep.figures += rep.transients["figures"]
    except KeyboardInterrupt:
        print("lce-jump reproduce: interrupted; finished sweeps are cached: rerun with --resume "
              "to continue", file=sys.stderr)
        return 130
    total = time.perf_counter() - t0
    if args.bench:
        with rep._stage("standalone speed figures (uncached)"):
            rep.run_bench()
    rep.write_report(total)
    rep.write_json(out / "reproduction.json")
    big = [f for f in rep.figures if (out / f).stat().st_size > 150_000]
    print(f"lce-jump reproduce: {len(rep.figures)} figures, report {report}; total {total:.1f} s")
    if big:
        print(f"  warning: figures over 150 kB: {', '.join(big)}", file=sys.stderr)
    return 0


def register(subparsers) -> None:
    """Add ``lce-jump reproduce`` to the ``lce-jump`` parser."""

    sp = subparsers.add_parser(
        "reproduce", help="regenerate every figure of the paper and docs/reproduction.md",
        description="Recompute every figure of Sun et al. (2023), Figs. 3-27, with ensembles "
                    "and a tolerance check, the basin and regime maps, and write the report.")
    sp.add_argument("-o", "--output", default="docs/figures", help="figure folder (default docs/figures)")
    sp.add_argument("--report", default=None,
                    help="report path (default docs/reproduction.md with the default folder, else FOLDER/reproduction.md)")
    sp.add_argument("--quick", action="store_true", help="a small smoke run (minutes -> seconds; not the reproduction)")
    sp.add_argument("--bench", action="store_true",
                    help="also time the standalone Fig. 7 commands (1 and 32 starts, uncached) for the Speed section")
    sp.add_argument("--cache", metavar="DIR", default=None,
                    help="folder of the per-value result cache (default: the user cache folder)")
    sp.add_argument("--no-cache", action="store_true", help="keep no cache on disk")
    sp.add_argument("--resume", action="store_true", help="reuse finished sweeps from the cache")
    sp.add_argument("--no-progress", action="store_true", help="no progress bars")
    sp.add_argument("--transients", action="store_true",
                    help="add the long-horizon stage (every example point and Figs. 7, 15, 23 "
                         "run until settled or --horizon): 161 s more, measured on the 2-core "
                         "machine at a load average of 3.7 (160 CPU seconds)")
    sp.add_argument("--horizon", type=float, default=50000.0,
                    help="horizon of --transients (default 50000)")
    sp.add_argument("--no-limit", action="store_true",
                    help="run --transients even when its estimated memory or CPU time is above "
                         "the limits (4 GB, 2 CPU hours)")
    add_ray_arg(sp)
    sp.set_defaults(func=cmd_reproduce)
