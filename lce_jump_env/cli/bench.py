"""``lce-jump bench``: speed and accuracy of the integrators, printed as tables.

Every timing is the median of several runs in this process; ratios are against baselines run in
the same process. Accuracy is measured against a tight-tolerance reference of the event
integrator (``rtol = atol = 1e-13``), which the small-step RK4 runs approach as h -> 0.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from typing import Callable

import numpy as np

from .. import physics as ph
from ..analysis.orbits import find_periodic_orbit
from ..params import DEFAULT_STATE0, BalloonParams
from ..simulate import EVENT_RTOL, EVENT_RTOL_FAST, H_MAX, simulate

_REF_TOL = 1e-13


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    fn()  # compile / warm up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def _table(title: str, header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    line = "| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |"
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    body = ["| " + " | ".join(c.ljust(w) for c, w in zip(r, widths)) + " |" for r in rows]
    return "\n".join([f"\n{title}\n", line, sep, *body])


def _apex_error(heights: np.ndarray, ref: np.ndarray) -> float:
    n = min(heights.size, ref.size)
    if n == 0 or abs(heights.size - ref.size) > 1:
        return float("inf")
    return float(np.max(np.abs(heights[:n] - ref[:n])))


def run_bench(quick: bool = False, repeats: int = 5) -> dict:
    """Run every benchmark; returns the measurements and prints the tables."""
    t_long = 200.0 if quick else 1000.0
    p47 = BalloonParams(I=0.47)
    pa = p47.as_array()
    res: dict = {"repeats": repeats, "t_long": t_long}

    # 1. RK4 cost per step: the rk4 method (events, no output) against a hand-tight scalar loop
    n_steps = 200_000 if quick else 1_000_000
    s = np.array(DEFAULT_STATE0)
    ev = np.empty((1 << 16, ph.N_EV_COLS))
    out = np.empty((0, ph.N_OUT_COLS))
    t_bare = _median_time(lambda: ph.rk4_bare(s.copy(), 0.0, n_steps, 1e-4, pa), repeats)
    t_rk4 = _median_time(lambda: ph.rk4_integrate(s.copy(), 0.0, n_steps, 1e-4, pa, False, 0,
                                                  out, ev, 0.0), repeats)
    res["rk4_ns_per_step"] = t_rk4 / n_steps * 1e9
    res["rk4_bare_ns_per_step"] = t_bare / n_steps * 1e9
    print(_table("RK4 cost per step (h = 1e-4, I = 0.47, default start)",
                 ["kernel", "ns/step", "ratio to bare"],
                 [["hand-tight scalar RK4 (no events)", f"{res['rk4_bare_ns_per_step']:.1f}", "1.00"],
                  ["method='rk4' (events located)", f"{res['rk4_ns_per_step']:.1f}",
                   f"{t_rk4 / t_bare:.2f}"]]))

    # 2. Accuracy at t = 50 from the default start, and wall time of a long run per method
    ref50 = simulate(p47, 50.0, events_only=True, rtol=_REF_TOL, atol=_REF_TOL).final_state
    orbit = find_periodic_orbit(p47, period=2)
    t_orb = 20 * orbit.cycle_time
    ref_orb = simulate(p47, t_orb, state0=orbit.state, events_only=True, rtol=_REF_TOL,
                       atol=_REF_TOL).apex_heights
    res["orbit"] = dict(period=orbit.period, apex_heights=orbit.apex_heights.tolist(),
                        cycle_time=orbit.cycle_time)
    rows = []
    methods = [("rk4", dict(method="rk4", dt=1e-4), "rk4 h=1e-4 (paper)"),
               ("rk4_1e-5", dict(method="rk4", dt=1e-5), "rk4 h=1e-5"),
               ("rk4_loc", dict(method="rk4", dt=1e-4, locate_switch=True), "rk4 h=1e-4, switch located"),
               ("event", dict(method="event"), f"event rtol={EVENT_RTOL:g} (default)"),
               ("event_fast", dict(method="event", rtol=EVENT_RTOL_FAST, atol=EVENT_RTOL_FAST),
                f"event rtol={EVENT_RTOL_FAST:g} (fast setting)")]
    for key, kw, label in methods:
        t_span = t_long if not key.startswith("rk4_1e-5") else t_long / 10
        wall = _median_time(lambda: simulate(p47, t_span, events_only=True, **kw),
                            max(1, repeats // 2) if kw["method"] == "rk4" else repeats)
        e50 = float(np.max(np.abs(simulate(p47, 50.0, events_only=True, **kw).final_state - ref50)))
        eo = _apex_error(simulate(p47, t_orb, state0=orbit.state, events_only=True, **kw).apex_heights,
                         ref_orb)
        per_unit = wall / t_span
        res[key] = dict(wall_per_unit=per_unit, err_t50=e50, err_orbit_apex=eo)
        rows.append([label, f"{per_unit * 1e6:.1f}", f"{per_unit * 1000:.3f}", f"{e50:.2e}", f"{eo:.2e}"])
    base = res["rk4"]["wall_per_unit"]
    for r, (key, _, _) in zip(rows, methods):
        r.append(f"{base / res[key]['wall_per_unit']:.1f}x")
    print(_table(f"Methods at I = 0.47 (wall time from a run of {t_long:g} time units; errors against "
                 f"event rtol={_REF_TOL:g})",
                 ["method", "us per time unit", f"s per 1000 units", "|state err| at t=50",
                  f"apex err on period-{orbit.period} orbit", "speed vs rk4 1e-4"], rows))
    ev_ = res["event"]
    rk_ = res["rk4"]
    res["event_speedup_vs_rk4"] = rk_["wall_per_unit"] / ev_["wall_per_unit"]
    res["event_fast_speedup_vs_rk4"] = rk_["wall_per_unit"] / res["event_fast"]["wall_per_unit"]
    res["event_accuracy_gain_orbit"] = rk_["err_orbit_apex"] / max(ev_["err_orbit_apex"], 1e-300)

    # 3. Speed-accuracy curve of the event integrator
    rows = []
    curve = []
    for tol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12):
        wall = _median_time(lambda: simulate(p47, t_long, events_only=True, rtol=tol, atol=tol), repeats)
        tr = simulate(p47, t_long, events_only=True, rtol=tol, atol=tol)
        e50 = float(np.max(np.abs(simulate(p47, 50.0, events_only=True, rtol=tol, atol=tol).final_state - ref50)))
        eo = _apex_error(simulate(p47, t_orb, state0=orbit.state, events_only=True, rtol=tol,
                                  atol=tol).apex_heights, ref_orb)
        steps = (tr.n_steps + tr.n_rejected) / t_long
        curve.append(dict(tol=tol, wall_per_unit=wall / t_long, steps_per_unit=steps, err_t50=e50,
                          err_orbit_apex=eo))
        rows.append([f"{tol:g}", f"{wall / t_long * 1e6:.2f}", f"{steps:.1f}", f"{e50:.2e}", f"{eo:.2e}",
                     f"{base / (wall / t_long):.0f}x"])
    res["tolerance_curve"] = curve
    print(_table("Event integrator: speed-accuracy over tolerances (rtol = atol)",
                 ["tol", "us per time unit", "step attempts per unit", "|state err| at t=50",
                  "apex err on orbit", "speed vs rk4 1e-4"], rows))

    # 4. A batch across both cores (numba prange) against the same batch on one core
    n_traj = 16 if quick else 64
    t_b = 100.0 if quick else 500.0
    rng = np.random.default_rng(0)
    S0 = np.tile(np.array(DEFAULT_STATE0), (n_traj, 1))
    S0[:, 0] += 1e-6 * rng.standard_normal(n_traj)
    P = np.tile(pa, (n_traj, 1))

    def batch(serial: bool) -> None:
        S = S0.copy()
        M = ph.initial_modes(S, P)
        T = np.zeros(n_traj)
        H = np.full(n_traj, 1e-3)
        EV = np.empty((n_traj, 8, ph.N_EV_COLS))
        N = np.zeros(n_traj, dtype=np.int64)
        ST = np.zeros(n_traj, dtype=np.int64)
        RF = np.full(n_traj, np.inf)  # record nothing: pure integration speed
        TE = np.full(n_traj, t_b)
        if serial:
            for k in range(n_traj):
                ph.event_integrate(S[k], M[k], 0.0, t_b, P[k], EVENT_RTOL, EVENT_RTOL, 1e-3, H_MAX,
                                   0.0, 0.0, 0, out, EV[k], np.inf, 0, 1 << 40, -1)
        else:
            ph.batch_integrate(S, M, T, TE, H, P, EVENT_RTOL, EVENT_RTOL, H_MAX, EV, N, ST, RF, 0,
                               1 << 40, -1)

    t_ser = _median_time(lambda: batch(True), max(1, repeats // 2))
    t_par = _median_time(lambda: batch(False), max(1, repeats // 2))
    res["batch"] = dict(n=n_traj, t_span=t_b, serial_s=t_ser, parallel_s=t_par,
                        speedup=t_ser / t_par, threads=int(ph.nb.get_num_threads()))
    print(_table(f"Batch of {n_traj} trajectories x {t_b:g} time units (event, default tolerance)",
                 ["run", "wall s", "us per trajectory-time-unit", "speed-up"],
                 [["serial loop, one core", f"{t_ser:.3f}", f"{t_ser / n_traj / t_b * 1e6:.2f}", "1.00"],
                  [f"batch_integrate, prange ({res['batch']['threads']} threads)", f"{t_par:.3f}",
                   f"{t_par / n_traj / t_b * 1e6:.2f}", f"{t_ser / t_par:.2f}"]]))
    print(f"\nevent (default) vs rk4 h=1e-4: {res['event_speedup_vs_rk4']:.0f}x faster, "
          f"{res['event_accuracy_gain_orbit']:.0f}x more accurate on the orbit's apex heights; "
          f"state error at t=50: {ev_['err_t50']:.1e} (rk4: {rk_['err_t50']:.1e}); fast setting "
          f"rtol={EVENT_RTOL_FAST:g}: {res['event_fast_speedup_vs_rk4']:.0f}x faster, state error "
          f"at t=50: {res['event_fast']['err_t50']:.1e}")
    return res


def cmd_bench(args: argparse.Namespace) -> int:
    from .common import CLIError, check_writable

    if args.repeats < 1:
        raise CLIError(f"--repeats must be >= 1 (timed runs per measurement), got {args.repeats}")
    check_writable(args.json, "--json")
    res = run_bench(quick=args.quick, repeats=args.repeats)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)
        print(f"wrote {args.json}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmark the integrators (speed and accuracy tables)")
    p.add_argument("--quick", action="store_true", help="shorter runs (for a smoke check)")
    p.add_argument("--repeats", type=int, default=5, help="timed runs per measurement (median; default 5)")
    p.add_argument("--json", metavar="OUT.json", help="also write the measurements as JSON")
    p.set_defaults(func=cmd_bench)


if __name__ == "__main__":  # pragma: no cover
    from . import main

    sys.exit(main(["bench", *sys.argv[1:]]))
