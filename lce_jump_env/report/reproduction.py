"""The reproduction of the paper: every stage of ``lce-jump reproduce`` and the report
``docs/reproduction.md``.

:class:`_Reproduction` runs the stages (the example pairs, the energy balance, the bifurcation
diagrams, the maps beyond the paper, the paper's RK4) and keeps their numbers; its text half,
:class:`~.writer.ReportWriter`, fills the blocks of the template ``templates/reproduction.md``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from .common import json_default as _json_default
from .common import load_average as _load
from .paper import (PAPER_CLAIMS, PAPER_DIAGRAMS, PAPER_EXAMPLES, _pct, _short,  # noqa: F401
                    _z_two, claim_verdict)
from .writer import PAPER_ENERGY, ReportWriter, render  # noqa: F401 - PAPER_ENERGY: also here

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


class _Reproduction(ReportWriter):
    """Runs every stage, keeps the numbers and writes the figures; the report's text is
    :class:`~.writer.ReportWriter`'s (from the template ``templates/reproduction.md``)."""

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

    # -- the verdicts (the text is :class:`~.writer.ReportWriter`'s) ------------------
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
                why = render("verdict_lambda_", K=ex["K"])
        elif max(a1, a2) > 0:
            verdict = "partly"
            if expect == "periodic" and max(f1, f2) == 0:
                hs = sorted({r.regime.distinct_heights for r in e1 + e2 if r.regime.kind == "periodic"})
                why = render("verdict_heights_", heights="/".join(map(str, hs)), npts=npts)
            else:
                why = render("verdict_multistable_", f1=_pct(f1), f2=_pct(f2), expect=expect,
                             npts=render("verdict_npts_", npts=npts)
                             if expect == "periodic" and npts else "",
                             others=", ".join(k for k in kinds if not (k == expect)))
        else:
            verdict = "differs"
            if "rest" in kinds:
                why = render("verdict_rest_")
            else:
                why = render("verdict_none_", expect=expect, kinds=", ".join(kinds))
        return verdict, why, f1, f2, z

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
