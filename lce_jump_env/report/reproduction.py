"""The reproduction of the paper: every stage of ``lce-jump reproduce`` and the report
``docs/reproduction.md``.

:class:`_Reproduction` runs the stages (the example pairs, the energy balance, the bifurcation
diagrams, the maps beyond the paper, the paper's RK4), keeps their numbers and writes the report.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis import lit_equilibrium_radius, same_attractor
from ..params import dark_equilibrium_radius
from .common import json_default as _json_default
from .common import load_average as _load
from .paper import PAPER_CLAIMS, PAPER_DIAGRAMS, PAPER_EXAMPLES, _pct, _short, claim_verdict

#: The paper's energy statements (Figs. 4-5): I, window, Hertz work, damping work.
PAPER_ENERGY: tuple[tuple[float, tuple[float, float], float, float], ...] = (
    (0.47, (4788.0, 4802.0), 0.53, 0.53),
    (0.51, (4774.0, 4788.0), 5.44, 0.53),
    (0.51, (4788.0, 4802.0), 1.15, 1.97),
)


@dataclasses.dataclass(frozen=True)
class ReproduceConfig:
    """Sizes of the reproduction (the defaults are the full run; :data:`QUICK` is a smoke run)."""

    t_end: float = 5000.0
    transient: float = 3000.0
    num: int = 201  # values per bifurcation diagram
    tight_stride: int = 4  # the tolerance check recomputes every tight_stride-th value
    starts: int = 32  # ensemble per example point
    eps: float = 1e-9
    rtol: float = 1e-10
    tight_rtol: float = 1e-12
    ens_num: int = 101  # Fig. 7 as an ensemble diagram: values x ens_starts
    ens_starts: int = 8
    basin_n: int = 40
    map_n: int = 41
    map_t_end: float = 3000.0
    map_transient: float = 2000.0
    lyap_num: int = 101
    rk4: bool = True
    window_series: int = 142  # consecutive 14-unit windows of the I = 0.51 run
    quick: bool = False


QUICK = ReproduceConfig(t_end=1500.0, transient=900.0, num=21, starts=8, ens_num=11,
                        ens_starts=4, basin_n=8, map_n=6, map_t_end=1200.0, map_transient=700.0,
                        lyap_num=11, rk4=False, window_series=8, quick=True)


def _z_two(p1: float, n1: int, p2: float, n2: int) -> float:
    """Two-proportion z statistic (0 when both are 0 or 1)."""
    p = (p1 * n1 + p2 * n2) / (n1 + n2)
    if p in (0.0, 1.0):
        return 0.0
    return (p1 - p2) / math.sqrt(p * (1 - p) * (1 / n1 + 1 / n2))


class _Reproduction:
    """Runs every stage, keeps the numbers and writes the figures and the report."""

    def __init__(self, cfg: ReproduceConfig, out: Path, report: Path, cache: Path | None,
                 resume: bool, progress: bool, bench: bool):
        from ..analysis.sweeps import SweepSettings

        self.cfg = cfg
        self.out = out
        self.report = report
        self.cache = cache
        self.resume = resume
        self.progress = progress
        self.bench = bench
        self.timings: list[tuple[str, float, float, float]] = []  # name, wall, cpu, load
        self.st = SweepSettings(t_end=cfg.t_end, transient=cfg.transient, rtol=cfg.rtol,
                                atol=cfg.rtol, keep=300)
        self.st_tight = dataclasses.replace(self.st, rtol=cfg.tight_rtol, atol=cfg.tight_rtol)
        self.examples: dict[tuple[str, float], dict[str, Any]] = {}
        self.energy: dict[str, Any] = {}
        self.diagrams: dict[str, dict[str, Any]] = {}
        self.claims: list[dict[str, Any]] = []
        self.beyond: dict[str, Any] = {}
        self.rk4: dict[str, Any] = {}
        self.standalone: list[tuple[str, float, float]] = []
        self.figures: list[str] = []
        self.transients: dict[str, Any] | None = None  # the long-horizon stage (--transients)

    # -- helpers ------------------------------------------------------------------------
    @contextlib.contextmanager
    def _stage(self, name: str):
        print(f"  {name} ...", flush=True)
        t0 = time.perf_counter()
        c0 = time.process_time()
        yield
        dt = time.perf_counter() - t0
        self.timings.append((name, dt, time.process_time() - c0, _load()))
        print(f"  {name}: {dt:.1f} s", flush=True)

    def _fig(self, name: str) -> Path:
        self.figures.append(name)
        return self.out / name

    def _link(self, name: str) -> str:
        rel = os.path.relpath(self.out / name, self.report.parent)
        return rel.replace(os.sep, "/")

    def _sweep(self, param, values, starts=1, tight=False, continuation=False, **kw):
        from ..analysis.sweeps import bifurcation

        res = bifurcation(param, values, starts=starts, eps=self.cfg.eps,
                          continuation=continuation,
                          settings=self.st_tight if tight else self.st, cache_dir=self.cache,
                          resume=self.resume, progress=self.progress, **kw)
        if res.interrupted:
            raise KeyboardInterrupt
        return res

    # -- stage 1: the example pairs (Figs. 3, 6, ..., 26) ---------------------------------
    def run_examples(self) -> None:
        from ..analysis import (apex_sequence, classify_trajectory, conditional_lyapunov_batch,
                               poincare_section, zero_one_test)
        from ..params import BalloonParams
        from ..analysis.plots import plot_example_pair
        from ..simulate import simulate
        from ..analysis.sweeps import AttractorCatalogue

        cfg = self.cfg
        points = [(param, v) for _, param, vp, vc, _ in PAPER_EXAMPLES for v in (vp, vc)]
        for param, v in points:
            p = BalloonParams(**{param: v})
            ex: dict[str, Any] = dict(params=p)
            tr = simulate(p, cfg.t_end, dt_out=0.01, transient=cfg.transient, rtol=cfg.rtol,
                          atol=cfg.rtol)
            ex["tr"] = tr
            ex["regime"] = classify_trajectory(tr)
            ex["section"] = poincare_section(tr, "r_max", cfg.transient)
            h = apex_sequence(tr)
            ex["K"] = zero_one_test(h) if h.size >= 50 else float("nan")
            tt = simulate(p, cfg.t_end, events_only=True, transient=cfg.transient,
                          rtol=cfg.tight_rtol, atol=cfg.tight_rtol)
            ex["regime_tight"] = classify_trajectory(tt)
            h = apex_sequence(tt)
            ex["K_tight"] = zero_one_test(h) if h.size >= 50 else float("nan")
            cat = AttractorCatalogue()
            for key, tight in (("ens", False), ("ens_tight", True)):
                res = self._sweep(param, [v], starts=cfg.starts, tight=tight)
                runs = res.runs[0]
                ex[key] = runs
                ex[key + "_which"] = [cat.index(r.regime) for r in runs]
            ex["catalogue"] = cat
            self.examples[(param, v)] = ex
        # conditional Lyapunov exponents of every point, both tolerances, in one parallel call
        P = [self.examples[k]["params"] for k in points]
        lam = conditional_lyapunov_batch(P, t_end=cfg.t_end, transient=cfg.transient,
                                         rtol=cfg.rtol, atol=cfg.rtol)
        lam_t = conditional_lyapunov_batch(P, t_end=cfg.t_end, transient=cfg.transient,
                                           rtol=cfg.tight_rtol, atol=cfg.tight_rtol)
        for k, a, b in zip(points, lam, lam_t):
            self.examples[k]["lam"] = a
            self.examples[k]["lam_tight"] = b
        for fig, param, vp, vc, _ in PAPER_EXAMPLES:
            panels = []
            for v in (vp, vc):
                ex = self.examples[(param, v)]
                reg = ex["regime"]
                panels.append(dict(tr=ex["tr"], section=ex["section"],
                                   label=f"{param} = {v:g}: {reg.label}",
                                   n_points=reg.distinct_heights or None))
            plot_example_pair(panels, self._fig(f"fig{fig:02d}_{param}.png"),
                              title=f"Fig. {fig}: {param} = {vp:g} (paper: periodic) and "
                                    f"{vc:g} (paper: chaotic); default start, rtol = {cfg.rtol:g}")
        for ex in self.examples.values():
            ex.pop("tr")  # the time histories are large; the figures are written

    # -- stage 2: energy balance (Figs. 4-5) ---------------------------------------------
    def run_energy(self) -> None:
        from ..analysis import (cycle_work, orbit_window_work, poincare_section, work_balance,
                               work_from_samples, window_work_series)
        from ..params import BalloonParams
        from ..analysis.plots import plot_force_loops, plot_mechanism, plot_window_work
        from ..simulate import simulate

        cfg = self.cfg
        E: dict[str, Any] = {}
        for I, (a, b) in ((0.47, (4774.0, 4802.0)), (0.51, (4774.0, 4802.0))):
            p = BalloonParams(I=I)
            for tag, rtol in (("main", cfg.rtol), ("tight", cfg.tight_rtol)):
                wb, tr = work_balance(p, (a, b), dt=1e-4, rtol=rtol, atol=rtol,
                                      return_samples=True)
                wins = {}
                for w in ((4774.0, 4788.0), (4788.0, 4802.0)):
                    m = (tr.t >= w[0] - 1e-9) & (tr.t <= w[1] + 1e-9)
                    wins[w] = work_from_samples(tr.t[m], tr.y[m], tr.ydot[m], tr.r[m], p)
                reg, cyc = cycle_work(p, tr.final_state, t_settle=2000.0, t_record=1000.0,
                                      rtol=rtol, atol=rtol)
                E[(I, tag)] = dict(windows=wins, orbit=reg, cycle=cyc)
                if tag == "main" and I == 0.51:
                    plot_force_loops([dict(tr=tr, window=w, work=wins[w]) for w in wins],
                                     self._fig("fig05_energy_I0.51.png"),
                                     title=f"Fig. 5: I = 0.51, default start, rtol = {rtol:g}")
        # every coexisting attractor at I = 0.47 (from the example ensembles)
        p47 = BalloonParams(I=0.47)
        ex = self.examples[("I", 0.47)]
        cat = ex["catalogue"]
        runs = ex["ens"] + ex["ens_tight"]
        which = ex["ens_which"] + ex["ens_tight_which"]
        orbits = []
        for i in cat.ordered():
            reg = cat.regimes[i]
            rep = runs[which.index(i)]
            row: dict[str, Any] = dict(name=cat.name(i), regime=reg,
                                       fraction=(sum(1 for w in ex["ens_which"] if w == i) / len(ex["ens_which"]),
                                                 sum(1 for w in ex["ens_tight_which"] if w == i) / len(ex["ens_tight_which"])))
            if reg.kind == "periodic":
                r2, cyc = cycle_work(p47, rep.final_state, t_settle=300.0, t_record=300.0)
                tr = simulate(p47, 300.0, state0=rep.final_state, events_only=True)
                sec = poincare_section(tr, "r_max")
                s_orbit = sec[-1, 1:]
                ww = orbit_window_work(p47, s_orbit, r2.cycle_time, 14.0)
                row.update(cycle=cyc, cycle_time=r2.cycle_time, window=ww, state=s_orbit)
            elif reg.kind == "chaotic":
                ws = window_work_series(p47, rep.final_state, 0.0, max(4, cfg.window_series // 4),
                                        14.0)
                row.update(series=ws)
            orbits.append(row)
        E["orbits_047"] = orbits
        # Fig. 4 on the orbit whose 14-unit windows match the paper's 0.53 = 0.53 best, drawn
        # in the paper's time frame (the best window shown as t = 4788-4802)
        self.energy = E
        best = self._best_orbit_047()
        if best is not None:
            d, row, _, _ = best
            ww = row["window"]
            s_best = float(ww["start"][int(np.argmin(np.maximum(np.abs(ww["hertz"] - 0.53),
                                                               np.abs(ww["damping"] - 0.53))))])
            while s_best < 14.0:
                s_best += row["cycle_time"]
            wb, tr = work_balance(p47, (0.0, s_best + 14.0), state0=row["state"], dt=1e-4,
                                  return_samples=True)
            m = tr.t >= s_best - 1e-9
            win = work_from_samples(tr.t[m], tr.y[m], tr.ydot[m], tr.r[m], p47)
            keep = tr.t >= s_best - 14.0 - 1e-9
            for name in ("t", "y", "ydot", "r", "rdot", "phi", "lit"):
                setattr(tr, name, getattr(tr, name)[keep])
            plot_mechanism(tr, (s_best, s_best + 14.0), self._fig("fig04_energy_I0.47.png"),
                           work=win, t_shift=4788.0 - s_best,
                           title=f"Fig. 4: I = 0.47 on {row['name']}, the orbit matching the "
                                 f"paper's 0.53\nits best 14-unit window drawn as t = 4788-4802")
        # the distribution of 14-unit windows on the I = 0.51 run (windows on the paper's grid)
        p51 = BalloonParams(I=0.51)
        k0 = int(math.ceil(cfg.transient / 14.0))
        pre = simulate(p51, 14.0 * k0, events_only=True, rtol=cfg.rtol, atol=cfg.rtol)
        series = window_work_series(p51, pre.final_state, 14.0 * k0, cfg.window_series, 14.0,
                                    rtol=cfg.rtol, atol=cfg.rtol)
        E["series_051"] = series
        plot_window_work(np.array([w.hertz_work for w in series]),
                         np.array([w.damping_work for w in series]),
                         [(0.53, 5.44, "paper, t = 4774-4788"), (1.97, 1.15, "paper, t = 4788-4802")],
                         self._fig("fig05b_window_work_I0.51.png"),
                         title=f"I = 0.51: work over {len(series)} consecutive 14-unit windows "
                               f"from t = {14 * k0}")
        self.energy = E

    # -- stage 3: the bifurcation diagrams -----------------------------------------------
    def run_diagrams(self) -> None:
        from ..analysis.plots import plot_bifurcation

        cfg = self.cfg
        for fig, param, a, b in PAPER_DIAGRAMS:
            values = np.linspace(a, b, cfg.num)
            t0 = time.perf_counter()
            main = self._sweep(param, values)
            t_main = time.perf_counter() - t0
            tight = self._sweep(param, values[::cfg.tight_stride], tight=True)
            self.diagrams[fig] = dict(param=param, a=a, b=b, main=main, tight=tight,
                                      time=t_main, cached=main.n_cached)
            name = f"fig{fig.zfill(2) if fig[-1].isdigit() else fig.zfill(3)}_bifurcation_{param}.png"
            plot_bifurcation(main, self._fig(name), points=150,
                             title=f"Fig. {fig}: {param} = {a:g}-{b:g}, default start, "
                                   f"rtol = {cfg.rtol:g}")
            self.diagrams[fig]["figure"] = name
        # Fig. 7 as an ensemble: coexisting branches
        values = np.linspace(0.45, 0.55, cfg.ens_num)
        ens = self._sweep("I", values, starts=cfg.ens_starts)
        plot_bifurcation(ens, self._fig("fig07b_bifurcation_I_ensemble.png"), points=60,
                         title=f"Fig. 7 with {cfg.ens_starts} starts per value (perturbed by "
                               f"{cfg.eps:g}); blue: periodic runs, black: aperiodic")
        self.diagrams["7-ensemble"] = dict(param="I", main=ens, figure="fig07b_bifurcation_I_ensemble.png")
        # Fig. 17 by continuation from n1 = 0.61 downwards (a knob turned slowly)
        values = np.linspace(0.61, 0.57, cfg.num)
        cont = self._sweep("n1", values, continuation=True)
        plot_bifurcation(cont, self._fig("fig17b_bifurcation_n1_continuation.png"), points=150,
                         title="Fig. 17 by continuation: n1 swept from 0.61 down to 0.57, "
                               "each value starting from the previous final state")
        self.diagrams["17-continuation"] = dict(param="n1", main=cont,
                                                figure="fig17b_bifurcation_n1_continuation.png")
        for fig, kind, a, b, words in PAPER_CLAIMS:
            d = self.diagrams[fig]
            self.claims.append(dict(fig=fig, param=d["param"], kind=kind, a=a, b=b, words=words,
                                    main=self._claim(d["main"], kind, a, b),
                                    tight=self._claim(d["tight"], kind, a, b)))
        c = self._claim(cont, "switching", 0.57, 0.61)
        self.claims.append(dict(fig="17 (continuation)", param="n1", kind="switching", a=0.57,
                                b=0.61, words="frequent transitions between periodicity and chaos",
                                main=c, tight=None))

    @staticmethod
    def _claim(res, kind: str, a: float, b: float) -> dict[str, Any]:
        return claim_verdict(res, kind, a, b)

    # -- stage 4: beyond the paper -------------------------------------------------------
    def run_beyond(self) -> None:
        from ..analysis import conditional_lyapunov_batch, zero_one_test
        from ..params import BalloonParams
        from ..analysis.plots import plot_basin, plot_lyapunov_curve, plot_regime_map
        from ..analysis.sweeps import SweepSettings, basin_map, regime_map

        cfg = self.cfg
        st = SweepSettings(t_end=cfg.map_t_end, transient=cfg.map_transient, rtol=cfg.rtol,
                           atol=cfg.rtol, keep=20)
        t0 = time.perf_counter()
        basin = basin_map(BalloonParams(I=0.47), np.linspace(1.2, 4.0, cfg.basin_n),
                          np.linspace(0.8, 1.6, cfg.basin_n), settings=st, cache_dir=self.cache,
                          resume=self.resume, progress=self.progress)
        if basin.interrupted:
            raise KeyboardInterrupt
        self.timings.append(("  basin map", time.perf_counter() - t0, float("nan"), _load()))
        plot_basin(basin, self._fig("basin_I0.47.png"),
                   title=f"Basins of attraction at I = 0.47 ({cfg.basin_n} x {cfg.basin_n} starts)")
        t0 = time.perf_counter()
        rmap = regime_map("I", np.linspace(0.45, 0.55, cfg.map_n), "C0",
                          np.linspace(0.35, 0.45, cfg.map_n), settings=st, cache_dir=self.cache,
                          resume=self.resume, progress=self.progress)
        if rmap.interrupted:
            raise KeyboardInterrupt
        self.timings.append(("  regime map", time.perf_counter() - t0, float("nan"), _load()))
        plot_regime_map(rmap, self._fig("regime_map_I_C0.png"),
                        title=f"Regime map I x C0 ({cfg.map_n} x {cfg.map_n})")
        t0 = time.perf_counter()
        vals = np.linspace(0.45, 0.55, cfg.lyap_num)
        lam = conditional_lyapunov_batch([BalloonParams(I=v) for v in vals], t_end=cfg.t_end,
                                         transient=cfg.transient, rtol=cfg.rtol, atol=cfg.rtol)
        fig7 = self.diagrams["7"]["main"]
        Ks = np.array([zero_one_test(row[0].apex_tail) if row[0].apex_tail.size >= 50
                       else float("nan") for row in fig7.runs])
        self.timings.append(("  Lyapunov exponent and 0-1 test along Fig. 7",
                             time.perf_counter() - t0, float("nan"), _load()))
        plot_lyapunov_curve(vals, [x.exponent for x in lam], [x.stderr for x in lam], Ks,
                            self._fig("lyapunov_I.png"), K_values=fig7.values,
                            title="Along Fig. 7 (default start): conditional Lyapunov exponent "
                                  "and 0-1 test")
        self.beyond = dict(basin=basin, rmap=rmap, lam_values=vals, lam=lam, K=Ks,
                           K_values=fig7.values)

    # -- stage 5: the paper's own method -------------------------------------------------
    def run_rk4(self) -> None:
        from ..analysis import classify_trajectory, work_from_samples
        from ..params import BalloonParams
        from ..simulate import simulate

        cfg = self.cfg
        for I in (0.47, 0.51):
            p = BalloonParams(I=I)
            tr = simulate(p, cfg.t_end, method="rk4", dt=1e-4, events_only=True,
                          transient=cfg.transient)
            self.rk4[I] = dict(regime=classify_trajectory(tr), wall=tr.wall_time)
        p = BalloonParams(I=0.47)
        tr = simulate(p, 4802.0, method="rk4", dt=1e-4, dt_out=1e-4, transient=4788.0)
        self.rk4["window"] = work_from_samples(tr.t, tr.y, tr.ydot, tr.r, p)

    # -- optional: the standalone speed figures ------------------------------------------
    def run_bench(self) -> None:
        from ..analysis.sweeps import bifurcation

        values = np.linspace(0.45, 0.55, 201)
        for starts in (1, 32):
            t0 = time.perf_counter()
            bifurcation("I", values, starts=starts, settings=dataclasses.replace(self.st, keep=150),
                        progress=self.progress)
            self.standalone.append((f"lce-jump bifurcation --param I --start 0.45 --stop 0.55 "
                                    f"--num 201{' --starts 32' if starts > 1 else ''} --no-cache",
                                    time.perf_counter() - t0, _load()))

    # -- the report ------------------------------------------------------------------------
    def _ens_text(self, ex: dict[str, Any], key: str) -> str:
        cat = ex["catalogue"]
        which = ex[key + "_which"]
        n = len(which)
        counts: dict[int, int] = {}
        for w in which:
            counts[w] = counts.get(w, 0) + 1
        items = sorted(counts.items(), key=lambda kv: -kv[1])
        parts = [f"{_short(cat.regimes[i])} {c / n:.0%}" for i, c in items[:3]]
        rest = sum(c for _, c in items[3:])
        if rest:
            parts.append(f"{len(items) - 3} other {rest / n:.0%}")
        return "; ".join(parts)

    def _example_verdict(self, ex: dict[str, Any], expect: str, npts: int | None):
        def frac(runs, pred):
            return float(np.mean([pred(r.regime) for r in runs]))

        if expect == "periodic":
            def pred(g):
                return g.kind == "periodic" and (npts is None or g.distinct_heights == npts)

            def anyp(g):
                return g.kind == "periodic"
        else:
            def pred(g):
                return g.kind == "chaotic"
            anyp = pred
        e1, e2 = ex["ens"], ex["ens_tight"]
        f1, f2 = frac(e1, pred), frac(e2, pred)
        a1, a2 = frac(e1, anyp), frac(e2, anyp)
        z = _z_two(f1, len(e1), f2, len(e2))
        kinds = sorted({r.regime.kind for r in e1 + e2})
        if min(f1, f2) >= 0.5:
            verdict = "agrees"
            why = ""
            if (expect == "chaotic" and ex["lam"].exponent > 0 and ex["lam"].regime is not None
                    and ex["lam"].regime.kind == "chaotic"):
                why = f"lambda > 0, K = {ex['K']:.2f}"
        elif max(a1, a2) > 0:
            verdict = "partly"
            if expect == "periodic" and max(f1, f2) == 0:
                hs = sorted({r.regime.distinct_heights for r in e1 + e2 if r.regime.kind == "periodic"})
                why = (f"periodic, but with {'/'.join(map(str, hs))} distinct heights "
                       f"(paper: {npts})")
            else:
                why = (f"multistable: {_pct(f1)} / {_pct(f2)} of the starts "
                       f"({'periodic' if expect == 'periodic' else 'chaotic'}"
                       f"{f', {npts} heights' if expect == 'periodic' and npts else ''}), "
                       f"the others {', '.join(k for k in kinds if not (k == expect))}")
        else:
            verdict = "differs"
            if "rest" in kinds:
                why = "the beating dies from the default start: the balloon comes to rest"
            else:
                why = f"no start {expect}: {', '.join(kinds)}"
        return verdict, why, f1, f2, z

    def write_report(self, total: float) -> None:
        cfg = self.cfg
        L: list[str] = []
        w = L.append
        try:
            commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                    text=True, cwd=Path(__file__).parent, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            commit = ""
        from .. import __version__

        verdicts: list[str] = []
        # ---- examples table data
        ex_rows = []
        for fig, param, vp, vc, npts in PAPER_EXAMPLES:
            for v, expect in ((vp, "periodic"), (vc, "chaotic")):
                ex = self.examples[(param, v)]
                verdict, why, f1, f2, z = self._example_verdict(ex, expect, npts)
                verdicts.append(verdict)
                paper = (f"periodic, {npts} points" if expect == "periodic" and npts else
                         "periodic" if expect == "periodic" else "chaotic")
                ex_rows.append((fig, param, v, paper, ex, verdict, why, f1, f2, z))
        cl_rows = self.claims
        verdicts += [c["main"]["verdict"] for c in cl_rows if c["fig"] != "17 (continuation)"]
        verdicts += [s["verdict"] for s in self._energy_statements()]
        n_agree = verdicts.count("agrees")
        n_partly = verdicts.count("partly")
        n_diff = verdicts.count("differs")

        w("# Reproduction of Sun, Dai, Li & Xu (Polymers 2023, 15, 4651)")
        w("")
        t_long = sum(t[1] for t in self.timings if t[0].endswith("(--transients)"))
        w(f"Generated by `lce-jump reproduce{' --quick' if cfg.quick else ''}"
          f"{' --transients' if self.transients is not None else ''}` "
          f"(lce_jump_env {__version__}{f', commit {commit}' if commit else ''}) in "
          f"{total:.0f} s"
          f"{f' ({total - t_long:.0f} s without the long-horizon stage)' if t_long else ''}. "
          "Every number and figure below is recomputed by that command; "
          "nothing in this file is typed in by hand except the prose around the tables.")
        if cfg.quick:
            w("")
            w("**This is a quick smoke run (short runs, few values and starts): its numbers are "
              "not the reproduction. Run `lce-jump reproduce` for the real one.**")
        w("")
        w("## Summary")
        w("")
        w(f"{len(verdicts)} statements of the paper checked: **{n_agree} agree, {n_partly} agree "
          f"in part, {n_diff} differ**. The verdict rules are in [How to read the tables]"
          "(#how-the-numbers-are-made).")
        if self.transients is not None:
            from .transients import summary_text

            w(summary_text(self.transients))
        w("")
        self._summary_bullets(w)
        w("")
        self._methods(w)
        # ---- Section 3
        w("## Section 3: the two jumping modes (Fig. 3)")
        w("")
        self._example_table(w, [r for r in ex_rows if r[0] == 3])
        w("")
        w(f"![Fig. 3]({self._link('fig03_I.png')})")
        w("")
        self._energy_section(w)
        w("## Section 4: effects of the eleven parameters")
        w("")
        w("### The example pairs (Figs. 6, 8, ..., 26)")
        w("")
        w("Each figure of the paper shows one value it calls periodic and one it calls chaotic; "
          "the base is the Section 4 set (I = 0.5) with one parameter changed.")
        w("")
        self._example_table(w, [r for r in ex_rows if r[0] != 3])
        w("")
        for fig, param, *_ in PAPER_EXAMPLES[1:]:
            w(f"![Fig. {fig}]({self._link(f'fig{fig:02d}_{param}.png')})")
        w("")
        w("### The bifurcation diagrams (Figs. 7, 9, ..., 27)")
        w("")
        w(f"{cfg.num} values per diagram, one run per value from the default start, t = 0.."
          f"{cfg.t_end:g}, the last 150 apex heights after t = {cfg.transient:g} drawn (blue: the "
          "run is periodic, black: not). The tolerance check repeats every "
          f"{cfg.tight_stride}th value at rtol = {cfg.tight_rtol:g}. For an interval the paper "
          "calls periodic the verdict is *agrees* when at least 80% of the values are periodic "
          "(*partly* from 50%); for \"predominantly chaotic\" when at least 50% are chaotic "
          "(*partly* from 25%); for \"switches\" / \"no clear boundary\" when both regimes take at "
          "least 10% of the values and the regime changes at least 3 times.")
        w("")
        w("The column *z* compares the claim's fraction (periodic, or chaotic for a chaos "
          "claim) between the two tolerances as for the examples; with "
          f"1/{cfg.tight_stride} of the values at rtol {cfg.tight_rtol:g}, |z| < 2.6 means the "
          "tighter tolerance moves nothing beyond sampling noise, even where a borderline "
          "verdict flips.")
        w("")
        w("| Fig. | parameter, interval | the paper says | periodic / chaotic / rest "
          f"(rtol {cfg.rtol:g}) | regime changes | same at rtol {cfg.tight_rtol:g} | z | "
          "verdict |")
        w("|---|---|---|---|---|---|---|---|")
        for c in cl_rows:
            m, t = c["main"], c["tight"]
            key = "chaotic" if c["kind"] == "chaotic" else "periodic"
            tt = ("-" if t is None else
                  f"{_pct(t['periodic'])} / {_pct(t['chaotic'])} / {_pct(t['rest'])}, "
                  f"{t['verdict']}")
            z = ("-" if t is None or not t["n_runs"] else
                 f"{_z_two(m[key], m['n_runs'], t[key], t['n_runs']):+.1f}")
            w(f"| {c['fig']} | {c['param']} {c['a']:g}-{c['b']:g} | {c['words']} | "
              f"{_pct(m['periodic'])} / {_pct(m['chaotic'])} / {_pct(m['rest'])} "
              f"({m['n_values']} values) | {m['switches']} | {tt} | {z} | **{m['verdict']}** |")
        w("")
        for fig, param, a, b in PAPER_DIAGRAMS:
            d = self.diagrams[fig]
            w(f"![Fig. {fig}]({self._link(d['figure'])})")
        w("")
        if self.transients is not None:
            from .transients import write_section

            write_section(w, self.transients, self._link,
                          {(r[1], r[2]): r[5] for r in ex_rows},
                          command=f"lce-jump reproduce --transients --horizon "
                                  f"{self.transients['settings'].horizon:g}")
        self._beyond_section(w)
        self._rk4_section(w)
        self._why_section(w)
        self._speed_section(w, total)
        self._missing_section(w)
        self.report.parent.mkdir(parents=True, exist_ok=True)
        self.report.write_text("\n".join(L) + "\n")

    def _summary_bullets(self, w) -> None:
        ex47 = self.examples[("I", 0.47)]
        ex51 = self.examples[("I", 0.51)]
        E = self.energy
        m47 = E[(0.47, "main")]
        w47 = m47["windows"][(4788.0, 4802.0)]
        n = len(ex47["ens"])
        per = np.mean([r.regime.kind == "periodic" for r in ex47["ens"]])
        two = np.mean([r.regime.kind == "periodic" and r.regime.distinct_heights == 2
                       for r in ex47["ens"]])
        w(f"* **I = 0.47 is multistable.** From the default start the balloon settles on "
          f"{ex47['regime'].label} (apex heights "
          f"{', '.join(f'{h:.4f}' for h in ex47['regime'].apex_heights[:4])}) at rtol = "
          f"{self.cfg.rtol:g}, but on {ex47['regime_tight'].label} at rtol = "
          f"{self.cfg.tight_rtol:g}. Of {n} starts perturbed by {self.cfg.eps:g}, "
          f"{_pct(per)} end periodic ({_pct(two)} on orbits with two distinct jump heights, "
          f"the paper's description) and the rest stay chaotic to t = {self.cfg.t_end:g}: "
          f"{len(ex47['catalogue'].regimes)} attractors coexist.")
        lam = ex51["lam"]
        c1 = np.mean([r.regime.kind == "chaotic" for r in ex51["ens"]])
        c2 = np.mean([r.regime.kind == "chaotic" for r in ex51["ens_tight"]])
        w(f"* **I = 0.51 is {'chaotic' if min(c1, c2) >= 0.5 else 'not reliably chaotic'}**"
          f"{', as the paper says' if min(c1, c2) >= 0.5 else ''}: {_pct(c1)} / {_pct(c2)} of "
          f"the starts at rtol {self.cfg.rtol:g} / {self.cfg.tight_rtol:g}; from the default "
          f"start the conditional Lyapunov exponent of the height is {lam.exponent:+.3f} +- "
          f"{lam.stderr:.3f} per unit time, 0-1 test K = {ex51['K']:.2f}; at I = 0.47 the "
          f"exponent on the orbit reached is {ex47['lam'].exponent:+.3f} (stable).")
        best = self._best_orbit_047()
        if best is not None:
            d, row, h, dd = best
            w(f"* **Energy (Fig. 4)**: the paper's 0.53 = 0.53 over 14 time units at I = 0.47 "
              f"is a window of **{row['name']}** (Hertz {h:.3f}, damping {dd:.3f}); over one "
              f"whole cycle of that orbit both are {row['cycle'].hertz_work:.4f}. A 14-unit "
              "window is not a whole number of cycles, so its two works differ by the change of "
              f"mechanical energy. The default start reaches {m47['orbit'].label} here, whose "
              f"window t = 4788-4802 gives {w47.hertz_work:.3f} / {w47.damping_work:.3f}. The "
              "chaotic windows of Fig. 5 can only be compared as a distribution.")
        cont = self.diagrams["17-continuation"]["main"]
        last = cont.runs[-1][0].regime
        ex57 = self.examples[("n1", 0.57)]
        w(f"* **n1 = 0.57 (paper: chaotic)**: from the default start "
          f"{'the beating dies and the balloon comes to rest' if ex57['regime'].kind == 'rest' else 'the run is ' + ex57['regime'].label}; the beating limit cycle still "
          f"exists there, and sweeping n1 down from 0.61 by continuation keeps it: "
          f"{last.label} at n1 = {cont.values[-1]:g}. The unstated initial state decides.")
        rp = self.diagrams["27"]["main"]
        rest = np.mean([row[0].regime.kind == "rest" for row in rp.runs])
        s27b = self.diagrams["27b"]["main"].interval_summary(1.05, 1.2)
        w(f"* **Fig. 27 (R_p = 0.6-1.0)**: the balloon is at rest for {_pct(rest)} of the "
          f"values (lit: its lit equilibrium radius {lit_equilibrium_radius(rp.base):.3f} lies "
          "above R_p, so the coating never closes), against the paper's "
          "\"no clear boundary between periodic and chaotic\"; the paper's own examples "
          f"(1.2 and 1.05) lie outside that range, and over 1.05-1.2 the runs are "
          f"{_pct(s27b['chaotic'])} chaotic and {_pct(s27b['periodic'])} periodic.")

    def _methods(self, w) -> None:
        cfg = self.cfg
        w("## How the numbers are made")
        w("")
        w(f"* **Integrator**: the event-driven DOP853 core (`method=\"event\"`), rtol = atol = "
          f"{cfg.rtol:g}, light switches and contact changes located exactly; every run from "
          f"t = 0 to {cfg.t_end:g}, statistics after a transient of {cfg.transient:g}. "
          "The paper used fixed-step RK4 with h = 1e-4 ([below](#the-papers-method-rk4-at-h--1e-4)).")
        w("* **Initial state**: the paper states none; the project's default is the stress-free "
          "balloon at rest, 0.5 above contact: (y, ydot, r, rdot, phi) = (1.5, 0, 1, 0, 0).")
        w("* **Poincare section**: the state at every maximum of r. The beating (r, rdot, phi) "
          "does not depend on the height, so its own period (about 3.39) strobes the height "
          "once per beating cycle. A periodic orbit of period *k* beats shows *k* points; it "
          "may jump fewer than *k* times per cycle. The paper's \"number of points on the "
          "Poincare map\" is compared with the number of **distinct jump heights** of the "
          "orbit (e.g. `P4, 2 heights`: 4 beats per cycle, 2 jumps of two heights), which is "
          "what its time histories and point counts describe.")
        w("* **Regime**: periodic with period *k* <= 32 beats when the last max(4k, 16) section "
          "points (y, ydot) repeat to 1e-6 (absolute and relative); *chaotic* otherwise (an "
          "unfinished transient would count here; at the example points the Lyapunov exponent "
          "and the 0-1 test confirm); *rest* when no light switch happens after the transient "
          "(the beating died).")
        w(f"* **Tolerance check**: every run is repeated at rtol = {cfg.tight_rtol:g}. Single "
          "runs can change attractor under that change (the basins are fractal), so what must "
          f"not change are the **fractions of an ensemble**: {cfg.starts} starts, the default "
          f"state and {cfg.starts - 1} copies with y0 perturbed by {cfg.eps:g} x N(0, 1) "
          "(seeded). The column *z* is the two-proportion z statistic of the claim's fraction "
          "between the two tolerances; |z| < 2.6 (99%) means the tighter tolerance changes "
          "nothing the ensemble can resolve.")
        w("* **Chaos measures**: the full system is autonomous, so its largest Lyapunov exponent "
          "is never negative (a shift along the beating gives 0). Reported is the *conditional* "
          "exponent of the height subsystem driven by the same r(t): two trajectories with the "
          "same (r, rdot, phi) and (y, ydot) 1e-7 apart, advanced together in chunks of 1 time "
          "unit and renormalised to 1e-7 after each chunk (deferred while the two are in "
          "different contact modes), with the partner's beating reset to the reference's. "
          f"Averaged over t = {cfg.transient:g}-{cfg.t_end:g}; +- is the standard error of 20 "
          "block means. The chunked run takes other steps than one long run, so it is one more "
          "member of the ensemble: where it ends on another attractor than the default-start "
          "run, the table names that attractor beside the exponent. Validated on the logistic map (ln 2) and on the stable orbit at "
          "I = 0.47 (negative). *K* is the Gottwald-Melbourne 0-1 test on the apex heights "
          "(median over 100 frequencies): near 0 regular, near 1 chaotic.")
        w("* **Energy**: the net work of the Hertz force, integral of F_H ydot dt, and the "
          "magnitude of the damping's work, beta times the integral of ydot^2 dt, per unit mass "
          "as in Eq. 15, by the trapezoidal rule on the integrator's dense output sampled every "
          "1e-4 (hundreds of samples per contact); the quadrature is checked against the change "
          "of ydot^2/2 + g y over the window (residual below 1e-6).")
        w("* **Verdicts**: *agrees* when the paper's statement holds for at least half of the "
          "ensemble at both tolerances; *partly* when it holds for some starts (multistability) "
          "or holds with a different count; *differs* when no start shows it.")
        w("")

    def _example_table(self, w, rows) -> None:
        cfg = self.cfg
        w(f"| Fig. | value | the paper | default start, rtol {cfg.rtol:g} / {cfg.tight_rtol:g} | "
          f"{cfg.starts} starts, rtol {cfg.rtol:g} | {cfg.starts} starts, rtol "
          f"{cfg.tight_rtol:g} | z | lambda (1e-10 / 1e-12) | K | verdict |")
        w("|---|---|---|---|---|---|---|---|---|---|")
        def lam_text(lam, reg):
            own = lam.regime
            if own is None or same_attractor(own, reg):
                return f"{lam.exponent:+.3f}"
            return f"{lam.exponent:+.3f} ({_short(own)})"

        for fig, param, v, paper, ex, verdict, why, f1, f2, z in rows:
            lam, lt = ex["lam"], ex["lam_tight"]
            w(f"| {fig} | {param} = {v:g} | {paper} | {_short(ex['regime'])} / "
              f"{_short(ex['regime_tight'])} | {self._ens_text(ex, 'ens')} | "
              f"{self._ens_text(ex, 'ens_tight')} | {z:+.1f} | "
              f"{lam_text(lam, ex['regime'])} / {lam_text(lt, ex['regime_tight'])} | "
              f"{ex['K']:.2f} | **{verdict}**{': ' + why if why else ''} |")

    def _best_orbit_047(self):
        """The I = 0.47 attractor whose 14-unit windows come closest to the paper's 0.53/0.53."""
        best = None
        for row in self.energy["orbits_047"]:
            if "window" in row:
                ww = row["window"]
                d = np.maximum(np.abs(ww["hertz"] - 0.53), np.abs(ww["damping"] - 0.53))
                i = int(np.argmin(d))
                if best is None or d[i] < best[0]:
                    best = (float(d[i]), row, float(ww["hertz"][i]), float(ww["damping"][i]))
        return best

    def _energy_statements(self) -> list[dict[str, str]]:
        E = self.energy
        out = []
        best = self._best_orbit_047()
        m47 = E[(0.47, "main")]
        w47 = m47["windows"][(4788.0, 4802.0)]
        if best is not None:
            d, row, h, dd = best
            out.append(dict(
                words="Fig. 4: at I = 0.47 over a 14-unit span (t = 4788-4802) the Hertz force "
                      "does positive work 0.53, equal to the damping's 0.53",
                project=f"a 14-unit window of {row['name']} gives {h:.3f} / {dd:.3f}; the "
                        f"default start reaches {_short(m47['orbit'])}, whose window "
                        f"4788-4802 gives {w47.hertz_work:.3f} / {w47.damping_work:.3f}",
                verdict="agrees" if d < 0.02 else ("partly" if d < 0.1 else "differs")))
        cyc = [r["cycle"] for r in E["orbits_047"] if "cycle" in r]
        cyc += [E[k]["cycle"] for k in E if isinstance(k, tuple) and E[k]["cycle"] is not None]
        if cyc:
            worst = max(abs(c.hertz_work - c.damping_work) / c.damping_work for c in cyc)
            out.append(dict(
                words="periodic jumping: the net work of the Hertz force balances the damping",
                project=f"on every periodic orbit met ({len(cyc)}), over one cycle, to a "
                        f"relative {worst:.0e}",
                verdict="agrees" if worst < 1e-5 else "differs"))
        s = E["series_051"]
        hs = np.array([x.hertz_work for x in s])
        ds = np.array([x.damping_work for x in s])
        more = float(np.mean(hs > ds))
        out.append(dict(
            words="Fig. 5: chaotic jumping at I = 0.51: over some spans the Hertz work exceeds "
                  "the damping, over others it falls short",
            project=f"Hertz > damping in {_pct(more)} of {hs.size} consecutive 14-unit windows",
            verdict="agrees" if 0.1 <= more <= 0.9 else "differs"))
        sh, sd = np.std(hs), np.std(ds)
        for (I, win, ph_, pd_) in PAPER_ENERGY[1:]:
            dist = np.hypot((hs - ph_) / sh, (ds - pd_) / sd)
            i = int(np.argmin(dist))
            inside = hs.min() <= ph_ <= hs.max() and ds.min() <= pd_ <= ds.max()
            out.append(dict(
                words=f"Fig. 5: over t = {win[0]:g}-{win[1]:g} the Hertz work is {ph_:.2f} and "
                      f"the damping {pd_:.2f}",
                project=f"a single chaotic window cannot be reproduced; the nearest of the "
                        f"{hs.size} windows: {hs[i]:.2f} / {ds[i]:.2f}"
                        f"{'' if inside else ' (the pair lies outside the range met)'}",
                verdict="partly" if inside else "differs"))
        return out

    def _energy_section(self, w) -> None:
        E = self.energy
        cfg = self.cfg
        w("## Section 3.2: the energy balance (Figs. 4-5)")
        w("")
        w("| the paper says | the project finds | verdict |")
        w("|---|---|---|")
        for s in self._energy_statements():
            w(f"| {s['words']} | {s['project']} | **{s['verdict']}** |")
        w("")
        w("Work per unit mass over the paper's windows, from the default start. Which orbit a "
          "start reaches is sensitive, so the orbit reached is named, and the balance is given "
          "on every coexisting orbit below.")
        w("")
        w(f"| I | window | paper: Hertz / damping | rtol {cfg.rtol:g}: Hertz / damping "
          f"(orbit) | rtol {cfg.tight_rtol:g}: Hertz / damping (orbit) |"
          + (" RK4 h = 1e-4 |" if self.rk4 else ""))
        w("|---|---|---|---|---|" + ("---|" if self.rk4 else ""))
        for I, win, ph_, pd_ in PAPER_ENERGY:
            a = E[(I, "main")]
            b = E[(I, "tight")]
            wa, wb_ = a["windows"][win], b["windows"][win]
            rk = ""
            if self.rk4:
                rk = (f" {self.rk4['window'].hertz_work:.3f} / {self.rk4['window'].damping_work:.3f}"
                      f" ({_short(self.rk4[0.47]['regime'])}) |" if I == 0.47 else " - |")
            w(f"| {I:g} | {win[0]:g}-{win[1]:g} | {ph_:.2f} / {pd_:.2f} | {wa.hertz_work:.3f} / "
              f"{wa.damping_work:.3f} ({_short(a['orbit'])}) | {wb_.hertz_work:.3f} / "
              f"{wb_.damping_work:.3f} ({_short(b['orbit'])}) |{rk}")
        w("")
        w("**Every attractor at I = 0.47** (found by the ensembles of Fig. 3): on a periodic "
          "orbit the Hertz work equals the damping work over each whole cycle; a 14-unit window "
          "(the paper's) is not a whole number of cycles, so its two works depend on where it "
          "starts: the ranges below are over all window starts within one cycle, and *distance* "
          "is the smallest max(|Hertz - 0.53|, |damping - 0.53|) over those starts.")
        w("")
        w(f"| attractor | share of starts (rtol {cfg.rtol:g} / {cfg.tight_rtol:g}) | cycle | "
          "Hertz = damping per cycle | 14-unit window: Hertz | damping | distance to 0.53/0.53 |")
        w("|---|---|---|---|---|---|---|")
        for row in E["orbits_047"]:
            fr = f"{_pct(row['fraction'][0])} / {_pct(row['fraction'][1])}"
            if "window" in row:
                ww = row["window"]
                dist = float(np.min(np.maximum(np.abs(ww["hertz"] - 0.53),
                                               np.abs(ww["damping"] - 0.53))))
                w(f"| {row['name']} | {fr} | {row['cycle_time']:.3f} | "
                  f"{row['cycle'].hertz_work:.4f} = {row['cycle'].damping_work:.4f} | "
                  f"{ww['hertz'].min():.3f} to {ww['hertz'].max():.3f} | "
                  f"{ww['damping'].min():.3f} to {ww['damping'].max():.3f} | {dist:.3f} |")
            elif "series" in row:
                hs = np.array([x.hertz_work for x in row["series"]])
                ds = np.array([x.damping_work for x in row["series"]])
                dist = float(np.min(np.maximum(np.abs(hs - 0.53), np.abs(ds - 0.53))))
                w(f"| {row['name']} | {fr} | - | - | {hs.min():.3f} to {hs.max():.3f} "
                  f"({hs.size} windows) | {ds.min():.3f} to {ds.max():.3f} | {dist:.3f} |")
            else:
                w(f"| {row['name']} | {fr} | - | - | - | - | - |")
        best = self._best_orbit_047()
        if best is not None:
            w("")
            w(f"The paper's 0.53 = 0.53 matches **{best[1]['name']}** best (distance "
              f"{best[0]:.3f}).")
        s = E["series_051"]
        hs = np.array([x.hertz_work for x in s])
        ds = np.array([x.damping_work for x in s])
        more = np.mean(hs > ds)
        w("")
        w(f"**The chaotic run at I = 0.51** over {hs.size} consecutive 14-unit windows on the "
          f"paper's grid (t = {s[0].t_start:g}-{s[-1].t_end:g}): the Hertz work exceeds the "
          f"damping in {_pct(more)} of the windows (energy is gained in some windows and lost "
          f"in others, the paper's point); Hertz work {np.percentile(hs, 5):.2f} to "
          f"{np.percentile(hs, 95):.2f} and damping {np.percentile(ds, 5):.2f} to "
          f"{np.percentile(ds, 95):.2f} (5-95%). The paper's windows: Hertz 5.44 lies at the "
          f"{100 * np.mean(hs < 5.44):.0f}th percentile of the Hertz work, damping 0.53 at the "
          f"{100 * np.mean(ds < 0.53):.0f}th and 1.97 at the {100 * np.mean(ds < 1.97):.0f}th "
          "percentile of the damping work. A chaotic run decorrelates from its start within a "
          "few hundred time units, so no integrator reproduces a particular window at t = 4774 "
          "(the rtol columns above already differ); only the distribution is reproducible.")
        w("")
        w(f"![Fig. 4]({self._link('fig04_energy_I0.47.png')})")
        w(f"![Fig. 5]({self._link('fig05_energy_I0.51.png')})")
        w(f"![windows]({self._link('fig05b_window_work_I0.51.png')})")
        w("")

    def _beyond_section(self, w) -> None:
        B = self.beyond
        cfg = self.cfg
        w("## Beyond the paper: multistability")
        w("")
        basin = B["basin"]
        cat = basin.catalogue
        n = basin.which.size
        parts = [f"{cat.name(i)} {cat.counts[i] / n:.0%}" for i in cat.ordered()[:6]]
        w(f"**Basins of attraction at I = 0.47** ({cfg.basin_n} x {cfg.basin_n} starts (y0, r0), "
          f"released from rest with phi0 = 0, t = {cfg.map_t_end:g}, rtol = {cfg.rtol:g}): "
          f"{len(cat.regimes)} outcomes; " + "; ".join(parts) + ".")
        rest_idx = [i for i, g in enumerate(cat.regimes) if g.kind == "rest"]
        is_rest = np.isin(basin.which, rest_idx)
        r_dark = dark_equilibrium_radius(basin.params)
        near = np.abs(basin.r0 - r_dark) < 0.1
        if is_rest.any():
            w(f"The rest outcome (the beating never starts) takes {_pct(is_rest[:, near].mean())} "
              f"of the starts with |r0 - {r_dark:.3f}| < 0.1 (the dark equilibrium radius) and "
              f"{_pct(is_rest[:, ~near].mean())} of the others: whether the balloon beats "
              "depends on r0 alone.")
        moving = ~is_rest
        if moving.any():
            same = (basin.which[1:, :] == basin.which[:-1, :]) & moving[1:, :] & moving[:-1, :]
            pairs = moving[1:, :] & moving[:-1, :]
            w(f"Among the beating starts, two neighbours in y0 reach the same attractor only "
              f"{_pct(same.sum() / max(pairs.sum(), 1))} of the time: the basins interleave "
              "on the scale of the grid, which is why single-start outcomes cannot be "
              "reproduced.")
        w("")
        w(f"![basins]({self._link('basin_I0.47.png')})")
        w("")
        rm = B["rmap"]
        kinds = rm.kind.ravel().tolist()
        w(f"**Regime map I x C0** ({cfg.map_n} x {cfg.map_n}, default start): periodic "
          f"{_pct(kinds.count('periodic') / len(kinds))}, chaotic "
          f"{_pct(kinds.count('chaotic') / len(kinds))}, rest {_pct(kinds.count('rest') / len(kinds))}"
          " of the cells.")
        per = rm.kind == "periodic"
        X, Y = np.meshgrid(rm.xs, rm.ys)
        lo = (X < 0.5) & (Y < 0.4)
        hi = (X > 0.5) & (Y > 0.4)
        w(f"The cells are periodic in {_pct(per[lo].mean())} of the corner I < 0.5, C0 < 0.4 and "
          f"in {_pct(per[hi].mean())} of the corner I > 0.5, C0 > 0.4: more light and more "
          "strain per unit of light both push the jumping into chaos.")
        w("")
        w(f"![regime map]({self._link('regime_map_I_C0.png')})")
        w("")
        lam = np.array([x.exponent for x in B["lam"]])
        vals = B["lam_values"]
        hi = vals > 0.5
        w(f"**Chaos measures along Fig. 7**: the conditional Lyapunov exponent is negative on "
          f"{_pct(np.mean(lam[~hi] < 0))} of the values I <= 0.5 and positive on "
          f"{_pct(np.mean(lam[hi] > 0))} of the values above 0.5; the 0-1 test (on the 300 "
          "apexes of each run) agrees above 0.5.")
        Kv, K = B["K_values"], B["K"]
        weak = []
        for v, x in zip(vals, B["lam"]):
            j = int(np.argmin(np.abs(Kv - v)))
            if (v <= 0.5 and x.regime is not None and x.regime.kind == "chaotic"
                    and x.exponent - 3 * x.stderr > 0 and K[j] < 0.5):
                weak.append((v, x.exponent))
        if weak:
            w(f"Below 0.5, {len(weak)} values are aperiodic with a small but significant "
              f"exponent (e.g. I = {weak[0][0]:.4g}: {weak[0][1]:+.3f}) and yet K < 0.5: weak "
              "chaos on a banded attractor (its Poincare section is a ring of short arcs near a "
              "periodic orbit, visited in a fixed order), which the 0-1 test on the apex "
              "heights reads as regular and the Lyapunov exponent resolves.")
        w("")
        w(f"![lyapunov]({self._link('lyapunov_I.png')})")
        w("")
        ens = self.diagrams["7-ensemble"]["main"]
        mixed = np.mean([len({r.regime.kind for r in row}) > 1 for row in ens.runs])
        w(f"**Fig. 7 as an ensemble** ({ens.values.size} values x {ens.starts} starts): at "
          f"{_pct(mixed)} of the values the starts disagree on the regime; the coexisting "
          "branches (periodic orbits drawn over the chaotic band) are what a single-start "
          "diagram hides.")
        w("")
        w(f"![ensemble]({self._link('fig07b_bifurcation_I_ensemble.png')})")
        w("")
        cont = self.diagrams["17-continuation"]["main"]
        rest = np.mean([row[0].regime.kind == "rest" for row in cont.runs])
        main = self.diagrams["17"]["main"]
        rest0 = np.mean([row[0].regime.kind == "rest" for row in main.runs])
        w(f"**Fig. 17 by continuation**: restarting every value from the default start, the "
          f"balloon comes to rest at {_pct(rest0)} of the n1 values; turning the knob from 0.61 "
          f"down instead (each value starting from the previous final state) it comes to rest at "
          f"{_pct(rest)}: the beating limit cycle coexists with the resting state, and the "
          "paper's chaotic n1 = 0.57 is reached this way.")
        w("")
        w(f"![continuation]({self._link('fig17b_bifurcation_n1_continuation.png')})")
        w("")

    def _rk4_section(self, w) -> None:
        w("## The paper's method: RK4 at h = 1e-4")
        w("")
        if not self.rk4:
            w("(skipped in this run)")
            w("")
            return
        r47, r51 = self.rk4[0.47]["regime"], self.rk4[0.51]["regime"]
        wb = self.rk4["window"]
        cat = self.examples[("I", 0.47)]["catalogue"]
        known = next((cat.name(i) for i, g in enumerate(cat.regimes) if same_attractor(g, r47)),
                     None)
        w("The paper integrates all five components with classic RK4 at h = 1e-4, the light "
          "decided at the start of each step (first order at each crossing of R_p, an error of "
          "order h per switch), from an unstated start. The same from the default start "
          f"(`method=\"rk4\"`): I = 0.47 gives {r47.label}"
          f"{' (apex heights ' + ', '.join(f'{h:.4f}' for h in r47.apex_heights[:4]) + ')' if r47.kind == 'periodic' else ''}"
          f"{', one of the attractors the event-integrator ensemble finds' if known else ', an attractor the event-integrator ensemble did not meet'}"
          f", and I = 0.51 gives {r51.label}; over t = 4788-4802 at I = 0.47 the Hertz work is "
          f"{wb.hertz_work:.3f} and the damping {wb.damping_work:.3f}. The step size is one "
          "more perturbation of the start: it decides which of the coexisting orbits a single "
          "run reaches, not which orbits exist.")
        w("")

    def _why_section(self, w) -> None:
        w("## Why the project differs where it does")
        w("")
        multi = []
        for _, param, vp, vc, _ in PAPER_EXAMPLES:
            for v in (vp, vc):
                if len(self.examples[(param, v)]["catalogue"].regimes) > 1:
                    multi.append(f"{param} = {v:g}")
        w(f"* **Multistability.** At {len(multi)} of the paper's {2 * len(PAPER_EXAMPLES)} "
          f"example points ({', '.join(multi)}) the {self.cfg.starts} nearby starts reach "
          "more than one attractor (I = 0.47: see the basin map). A single run reaches one of "
          "them, selected by perturbations far below any integrator's error; the paper shows "
          "one run, the project reports the fractions of an ensemble. Where the paper's orbit "
          "is a minority outcome the verdict is *partly*.")
        n1d = self.diagrams["17"]["main"]
        n1_rest = [v for v, row in zip(n1d.values, n1d.runs) if row[0].regime.kind == "rest"]
        rpd = self.diagrams["27"]["main"]
        rp_rest = [v for v, row in zip(rpd.values, rpd.runs) if row[0].regime.kind == "rest"]
        r_lit = lit_equilibrium_radius(rpd.base)
        r_dark = dark_equilibrium_radius(n1d.base.replace(n1=0.57))
        w("* **The unstated initial state.** The beating is a hard self-excited oscillation: "
          "it coexists with a balloon at rest, and whether it starts depends on (r0, rdot0, "
          "phi0) alone."
          + (f" From the default start (r0 = 1) it dies at {len(n1_rest)} of the "
             f"{n1d.values.size} values of n1, all <= {max(n1_rest):.4g} (the balloon rests "
             f"dark, at r = {r_dark:.3f} < R_p)" if n1_rest else "")
          + (f" and at {len(rp_rest)} of the {rpd.values.size} values of R_p, all <= "
             f"{max(rp_rest):.4g} (it rests lit, at the lit equilibrium r = {r_lit:.4f} > R_p: "
             "the coating never closes)" if rp_rest else "")
          + ". The paper's chaotic n1 = 0.57 is reached by continuation. Fig. 27's stated "
          "range 0.6-1.0 is probably a typo: the examples of Fig. 26 (1.05, 1.2) lie outside "
          "it.")
        w("* **The paper's step size.** RK4 at h = 1e-4 with the light decided per step is "
          "one more perturbation of a single run: it decides which coexisting orbit that run "
          "reaches.")
        w("* **Chaotic windows.** The Fig. 5 numbers belong to one chaotic trajectory at "
          "t = 4774; no two integrators agree on it there. The distribution over windows is "
          "the reproducible statement.")
        w("")

    def _speed_section(self, w, total: float) -> None:
        w("## Speed")
        w("")
        w(f"Measured on this machine ({os.cpu_count()} cores) during this run; the event "
          "integrator costs a few microseconds per simulated time unit per trajectory per "
          "core, and every sweep runs on both cores. CPU time counts both cores; the load "
          "average (1 min, at the end of the stage) above the 2 cores means other processes "
          "shared the machine and the wall times are longer than on an idle one.")
        w("")
        w("| stage | wall time | CPU time | load average |")
        w("|---|---|---|---|")
        rows, subs = [], []
        for row in self.timings:  # parts of a stage are timed before the stage ends
            if row[0].startswith("  "):
                subs.append(row)
            else:
                rows += [row] + subs
                subs = []
        for name, dt, cpu, load in rows + subs:
            name = "&nbsp;&nbsp;&nbsp;" + name.strip() if name.startswith("  ") else name
            w(f"| {name} | {dt:.1f} s | {'-' if not math.isfinite(cpu) else f'{cpu:.0f} s'} | "
              f"{load:.1f} |")
        cpu_total = sum(c for name, _, c, _ in self.timings
                        if not name.startswith("  ") and math.isfinite(c)
                        and not name.startswith("standalone"))
        w(f"| **lce-jump reproduce, total** | **{total:.0f} s** | **{cpu_total:.0f} s** | |")
        w("")
        w(f"On an idle machine the parallel stages take about half their CPU time: the whole "
          f"reproduction needs {cpu_total:.0f} CPU seconds, about {cpu_total / 2 / 60:.1f} "
          "minutes of wall time on two free cores.")
        w("")
        d7 = self.diagrams["7"]
        w(f"Fig. 7 alone ({self.cfg.num} values of I, t = {self.cfg.t_end:g}, one start each) "
          f"took {d7['time']:.1f} s inside this run"
          f"{' (from the cache)' if d7['cached'] else ''}.")
        if self.standalone:
            w("")
            w("| standalone command (uncached) | wall time | load average |")
            w("|---|---|---|")
            for cmd, dt, load in self.standalone:
                w(f"| `{cmd}` | {dt:.1f} s | {load:.1f} |")
        w("")

    def _missing_section(self, w) -> None:
        w("## What is not reproduced")
        w("")
        w("* The paper's exact trajectories (its initial state is not given, and in a "
          "multistable system with fractal basins they cannot be recovered).")
        w("* The individual chaotic windows of Fig. 5 (see above); the videos S1-S13.")
        w("* The paper's Poincare section is not defined in its text; the project uses the "
          "maxima of r and compares the paper's point counts with distinct jump heights.")
        w("")

    def write_json(self, path: Path) -> None:
        """A compact machine-readable summary of the verdicts and numbers."""
        ex_out = []
        for fig, param, vp, vc, npts in PAPER_EXAMPLES:
            for v, expect in ((vp, "periodic"), (vc, "chaotic")):
                ex = self.examples[(param, v)]
                verdict, why, f1, f2, z = self._example_verdict(ex, expect, npts)
                ex_out.append(dict(fig=fig, param=param, value=v, paper=expect,
                                   paper_points=npts if expect == "periodic" else None,
                                   regime=ex["regime"].to_dict(),
                                   regime_tight=ex["regime_tight"].to_dict(),
                                   ensemble=[r.regime.label for r in ex["ens"]],
                                   ensemble_tight=[r.regime.label for r in ex["ens_tight"]],
                                   lyapunov=ex["lam"].to_dict(),
                                   lyapunov_tight=ex["lam_tight"].to_dict(), K=ex["K"],
                                   K_tight=ex["K_tight"], verdict=verdict, why=why,
                                   fraction=f1, fraction_tight=f2, z=z))
        claims = [dict(c) for c in self.claims]
        energy = {f"I={I:g} {tag}": dict(
            windows={f"{a:g}-{b:g}": wb.to_dict() for (a, b), wb in d["windows"].items()},
            orbit=d["orbit"].to_dict(), cycle=None if d["cycle"] is None else d["cycle"].to_dict())
            for key, d in self.energy.items() if isinstance(key, tuple) for I, tag in [key]}
        data = dict(config=dataclasses.asdict(self.cfg), examples=ex_out, claims=claims,
                    energy=energy, timings=self.timings, standalone=self.standalone)
        if self.transients is not None:
            from .transients import to_json

            data["transients"] = to_json(self.transients, runs=False)
        path.write_text(json.dumps(data, default=_json_default, indent=1))
