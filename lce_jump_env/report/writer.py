"""The text of ``docs/reproduction.md``: the numbers of the stages put into the blocks of the
template ``templates/reproduction.md`` (package data).

The template holds the prose and the table layouts (``str.format`` fields, format specs
included); :class:`ReportWriter` computes the numbers each block needs, chooses the blocks (a
skipped stage, a sentence that holds only when ...) and joins them. It is the text half of
:class:`~.reproduction._Reproduction`, which runs the stages.
"""

from __future__ import annotations

import math
import os
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis import lit_equilibrium_radius, same_attractor
from ..params import dark_equilibrium_radius
from .common import Template
from .common import template_blocks as _template_blocks
from .paper import PAPER_DIAGRAMS, PAPER_EXAMPLES, _pct, _short, _z_two

__all__ = ["ReportWriter", "REPRODUCTION", "template_blocks", "render", "PAPER_ENERGY"]

#: The paper's energy statements (Figs. 4-5): I, window, Hertz work, damping work.
PAPER_ENERGY: tuple[tuple[float, tuple[float, float], float, float], ...] = (
    (0.47, (4788.0, 4802.0), 0.53, 0.53),
    (0.51, (4774.0, 4788.0), 5.44, 0.53),
    (0.51, (4788.0, 4802.0), 1.15, 1.97),
)

REPRODUCTION = Template("reproduction.md")


def template_blocks(name: str = "reproduction.md") -> dict[str, str]:
    """The blocks of a template (default: the report's), see :func:`.common.template_blocks`."""
    return _template_blocks(name)


def render(block: str, **fields: Any) -> str:
    """Block ``block`` of the reproduction template with ``fields`` filled in."""
    return REPRODUCTION.render(block, **fields)


_opt = REPRODUCTION.opt


def _heights(hs) -> str:
    return ", ".join(f"{h:.4f}" for h in hs[:4])


class ReportWriter:
    """The report half of :class:`~.reproduction._Reproduction` (the attributes it reads are
    set by the stages there)."""

    # -- table cells --------------------------------------------------------------------
    def _ens_text(self, ex: dict[str, Any], key: str) -> str:
        cat = ex["catalogue"]
        which = ex[key + "_which"]
        n = len(which)
        counts: dict[int, int] = {}
        for w in which:
            counts[w] = counts.get(w, 0) + 1
        items = sorted(counts.items(), key=lambda kv: -kv[1])
        parts = [render("ens_part_", regime=_short(cat.regimes[i]), share=c / n)
                 for i, c in items[:3]]
        rest = sum(c for _, c in items[3:])
        if rest:
            parts.append(render("ens_other_", n=len(items) - 3, share=rest / n))
        return "; ".join(parts)

    def _figure(self, alt: str, name: str) -> str:
        return render("figure_", alt=alt, link=self._link(name))

    # -- the whole report ---------------------------------------------------------------
    def write_report(self, total: float) -> None:
        from ..version import __version__

        cfg = self.cfg
        try:
            commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                    text=True, cwd=Path(__file__).parent, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            commit = ""
        verdicts: list[str] = []
        ex_rows = []
        for fig, param, vp, vc, npts in PAPER_EXAMPLES:
            for v, expect in ((vp, "periodic"), (vc, "chaotic")):
                ex = self.examples[(param, v)]
                verdict, why, f1, f2, z = self._example_verdict(ex, expect, npts)
                verdicts.append(verdict)
                paper = (render("paper_periodic_points_", npts=npts)
                         if expect == "periodic" and npts else expect)
                ex_rows.append((fig, param, v, paper, ex, verdict, why, f1, f2, z))
        cl_rows = self.claims
        verdicts += [c["main"]["verdict"] for c in cl_rows if c["fig"] != "17 (continuation)"]
        verdicts += [s["verdict"] for s in self._energy_statements()]

        t_long = sum(t[1] for t in self.timings if t[0].endswith("(--transients)"))
        flags = (" --quick" if cfg.quick else "") + (" --transients" if self.transients is not None
                                                     else "")
        parts = [render("header", flags=flags, version=__version__, total=total,
                        commit=_opt(commit, "commit_", commit=commit),
                        without_long=_opt(t_long, "without_long_", seconds=total - t_long))]
        if cfg.quick:
            parts.append(render("quick_note"))
        parts.append(render("summary", n_total=len(verdicts), n_agree=verdicts.count("agrees"),
                            n_partly=verdicts.count("partly"), n_diff=verdicts.count("differs")))
        if self.transients is not None:
            from .transients import summary_text

            parts.append(summary_text(self.transients))
        parts += [""] + self._summary_bullets() + [""]
        parts.append(render("methods", cfg=cfg, copies=cfg.starts - 1))
        parts.append(render("section3", table=self._example_table([r for r in ex_rows if r[0] == 3]),
                            fig3=self._link("fig03_I.png")))
        parts.append(self._energy_section())
        parts.append(render(
            "section4_examples", table=self._example_table([r for r in ex_rows if r[0] != 3]),
            figures="\n".join(self._figure(f"Fig. {fig}", f"fig{fig:02d}_{param}.png")
                              for fig, param, *_ in PAPER_EXAMPLES[1:])))
        rows = []
        for c in cl_rows:
            m, t = c["main"], c["tight"]
            key = "chaotic" if c["kind"] == "chaotic" else "periodic"
            tt = "-" if t is None else render("claim_tight_", periodic=_pct(t["periodic"]),
                                              chaotic=_pct(t["chaotic"]), rest=_pct(t["rest"]),
                                              verdict=t["verdict"])
            z = ("-" if t is None or not t["n_runs"] else
                 f"{_z_two(m[key], m['n_runs'], t[key], t['n_runs']):+.1f}")
            rows.append(render("claim_row", fig=c["fig"], param=c["param"], a=c["a"], b=c["b"],
                               words=c["words"], periodic=_pct(m["periodic"]),
                               chaotic=_pct(m["chaotic"]), rest=_pct(m["rest"]),
                               n_values=m["n_values"], switches=m["switches"], tight=tt, z=z,
                               verdict=m["verdict"]))
        parts.append(render("section4_diagrams", cfg=cfg, rows="\n".join(rows),
                            figures="\n".join(self._figure(f"Fig. {fig}", self.diagrams[fig]["figure"])
                                              for fig, *_ in PAPER_DIAGRAMS)))
        if self.transients is not None:
            from .transients import write_section

            lines: list[str] = []
            write_section(lines.append, self.transients, self._link,
                          {(r[1], r[2]): r[5] for r in ex_rows},
                          command=f"lce-jump reproduce --transients --horizon "
                                  f"{self.transients['settings'].horizon:g}")
            parts += lines
        parts += [self._beyond_section(), self._rk4_section(), self._why_section(),
                  self._speed_section(total), render("missing")]
        self.report.parent.mkdir(parents=True, exist_ok=True)
        self.report.write_text("\n".join(parts) + "\n")

    # -- sections -----------------------------------------------------------------------
    def _summary_bullets(self) -> list[str]:
        cfg = self.cfg
        ex47 = self.examples[("I", 0.47)]
        ex51 = self.examples[("I", 0.51)]
        m47 = self.energy[(0.47, "main")]
        w47 = m47["windows"][(4788.0, 4802.0)]
        per = np.mean([r.regime.kind == "periodic" for r in ex47["ens"]])
        two = np.mean([r.regime.kind == "periodic" and r.regime.distinct_heights == 2
                       for r in ex47["ens"]])
        out = [render("bullet_047", regime=ex47["regime"], regime_tight=ex47["regime_tight"],
                      heights=_heights(ex47["regime"].apex_heights), cfg=cfg,
                      n=len(ex47["ens"]), periodic=_pct(per), two=_pct(two),
                      n_attractors=len(ex47["catalogue"].regimes))]
        c1 = np.mean([r.regime.kind == "chaotic" for r in ex51["ens"]])
        c2 = np.mean([r.regime.kind == "chaotic" for r in ex51["ens_tight"]])
        chaotic = min(c1, c2) >= 0.5
        out.append(render("bullet_051", chaotic_or_not=render("chaotic_" if chaotic else "not_chaotic_"),
                          as_paper=_opt(chaotic, "as_paper_"), c1=_pct(c1), c2=_pct(c2), cfg=cfg,
                          lam=ex51["lam"], K=ex51["K"], lam47=ex47["lam"]))
        best = self._best_orbit_047()
        if best is not None:
            d, row, h, dd = best
            out.append(render("bullet_energy", row=row, h=h, d=dd, orbit=m47["orbit"], win=w47))
        cont = self.diagrams["17-continuation"]["main"]
        ex57 = self.examples[("n1", 0.57)]
        outcome = (render("comes_to_rest_") if ex57["regime"].kind == "rest"
                   else render("run_is_", regime=ex57["regime"]))
        out.append(render("bullet_n1", outcome=outcome, last=cont.runs[-1][0].regime,
                          value=cont.values[-1]))
        rp = self.diagrams["27"]["main"]
        rest = np.mean([row[0].regime.kind == "rest" for row in rp.runs])
        s27b = self.diagrams["27b"]["main"].interval_summary(1.05, 1.2)
        out.append(render("bullet_27", rest=_pct(rest), r_lit=lit_equilibrium_radius(rp.base),
                          chaotic=_pct(s27b["chaotic"]), periodic=_pct(s27b["periodic"])))
        return out

    def _example_table(self, rows) -> str:
        def lam_text(lam, reg):
            own = lam.regime
            if own is None or same_attractor(own, reg):
                return render("lam_", lam=lam)
            return render("lam_other_", lam=lam, attractor=_short(own))

        lines = [render("example_table", cfg=self.cfg)]
        for fig, param, v, paper, ex, verdict, why, f1, f2, z in rows:
            lines.append(render(
                "example_row", fig=fig, param=param, value=v, paper=paper,
                regime=_short(ex["regime"]), regime_tight=_short(ex["regime_tight"]),
                ens=self._ens_text(ex, "ens"), ens_tight=self._ens_text(ex, "ens_tight"), z=z,
                lam=lam_text(ex["lam"], ex["regime"]),
                lam_tight=lam_text(ex["lam_tight"], ex["regime_tight"]), K=ex["K"],
                verdict=verdict, why=_opt(why, "why_", why=why)))
        return "\n".join(lines)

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
                words=render("stmt_fig4_words_"),
                project=render("stmt_fig4_project_", name=row["name"], h=h, d=dd,
                               orbit=_short(m47["orbit"]), win=w47),
                verdict="agrees" if d < 0.02 else ("partly" if d < 0.1 else "differs")))
        cyc = [r["cycle"] for r in E["orbits_047"] if "cycle" in r]
        cyc += [E[k]["cycle"] for k in E if isinstance(k, tuple) and E[k]["cycle"] is not None]
        if cyc:
            worst = max(abs(c.hertz_work - c.damping_work) / c.damping_work for c in cyc)
            out.append(dict(words=render("stmt_balance_words_"),
                            project=render("stmt_balance_project_", n=len(cyc), worst=worst),
                            verdict="agrees" if worst < 1e-5 else "differs"))
        s = E["series_051"]
        hs = np.array([x.hertz_work for x in s])
        ds = np.array([x.damping_work for x in s])
        more = float(np.mean(hs > ds))
        out.append(dict(words=render("stmt_fig5_words_"),
                        project=render("stmt_fig5_project_", more=_pct(more), n=hs.size),
                        verdict="agrees" if 0.1 <= more <= 0.9 else "differs"))
        sh, sd = np.std(hs), np.std(ds)
        for (I, win, ph_, pd_) in PAPER_ENERGY[1:]:
            dist = np.hypot((hs - ph_) / sh, (ds - pd_) / sd)
            i = int(np.argmin(dist))
            inside = hs.min() <= ph_ <= hs.max() and ds.min() <= pd_ <= ds.max()
            out.append(dict(
                words=render("stmt_window_words_", win=win, paper_h=ph_, paper_d=pd_),
                project=render("stmt_window_project_", n=hs.size, h=hs[i], d=ds[i],
                               outside=_opt(not inside, "stmt_window_outside_")),
                verdict="partly" if inside else "differs"))
        return out

    def _energy_section(self) -> str:
        E = self.energy
        statements = "\n".join(render("statement_row", **s) for s in self._energy_statements())
        windows = []
        for I, win, ph_, pd_ in PAPER_ENERGY:
            a, b = E[(I, "main")], E[(I, "tight")]
            rk = ""
            if self.rk4:
                rk = (render("window_rk4_", w=self.rk4["window"],
                             regime=_short(self.rk4[0.47]["regime"])) if I == 0.47
                      else render("window_rk4_none_"))
            windows.append(render("window_row", I=I, win=win, paper_h=ph_, paper_d=pd_,
                                  a=a["windows"][win], orbit_a=_short(a["orbit"]),
                                  b=b["windows"][win], orbit_b=_short(b["orbit"]), rk4=rk))
        attractors = []
        for row in E["orbits_047"]:
            share = render("share_", a=_pct(row["fraction"][0]), b=_pct(row["fraction"][1]))
            if "window" in row:
                ww = row["window"]
                dist = float(np.min(np.maximum(np.abs(ww["hertz"] - 0.53),
                                               np.abs(ww["damping"] - 0.53))))
                attractors.append(render(
                    "attractor_row_periodic", name=row["name"], share=share,
                    cycle_time=row["cycle_time"], cycle=row["cycle"], h_min=ww["hertz"].min(),
                    h_max=ww["hertz"].max(), d_min=ww["damping"].min(),
                    d_max=ww["damping"].max(), dist=dist))
            elif "series" in row:
                hs = np.array([x.hertz_work for x in row["series"]])
                ds = np.array([x.damping_work for x in row["series"]])
                dist = float(np.min(np.maximum(np.abs(hs - 0.53), np.abs(ds - 0.53))))
                attractors.append(render("attractor_row_chaotic", name=row["name"], share=share,
                                         h_min=hs.min(), h_max=hs.max(), n=hs.size,
                                         d_min=ds.min(), d_max=ds.max(), dist=dist))
            else:
                attractors.append(render("attractor_row_other", name=row["name"], share=share))
        best = self._best_orbit_047()
        s = E["series_051"]
        hs = np.array([x.hertz_work for x in s])
        ds = np.array([x.damping_work for x in s])
        return render(
            "energy_section", cfg=self.cfg, statements=statements,
            rk4_head=_opt(self.rk4, "rk4_head_"), rk4_rule=_opt(self.rk4, "rk4_rule_"),
            windows="\n".join(windows), attractors="\n".join(attractors),
            best=_opt(best, "best_orbit_", name=best[1]["name"] if best else "",
                      dist=best[0] if best else 0.0),
            n_windows=hs.size, t_from=s[0].t_start, t_to=s[-1].t_end, more=_pct(np.mean(hs > ds)),
            h5=np.percentile(hs, 5), h95=np.percentile(hs, 95), d5=np.percentile(ds, 5),
            d95=np.percentile(ds, 95), p544=100 * np.mean(hs < 5.44),
            p053=100 * np.mean(ds < 0.53), p197=100 * np.mean(ds < 1.97),
            fig4=self._link("fig04_energy_I0.47.png"), fig5=self._link("fig05_energy_I0.51.png"),
            fig5b=self._link("fig05b_window_work_I0.51.png"))

    def _beyond_section(self) -> str:
        B = self.beyond
        basin = B["basin"]
        cat = basin.catalogue
        n = basin.which.size
        outcomes = "; ".join(render("outcome_", name=cat.name(i), share=cat.counts[i] / n)
                             for i in cat.ordered()[:6])
        rest_idx = [i for i, g in enumerate(cat.regimes) if g.kind == "rest"]
        is_rest = np.isin(basin.which, rest_idx)
        r_dark = dark_equilibrium_radius(basin.params)
        near = np.abs(basin.r0 - r_dark) < 0.1
        rest = _opt(is_rest.any(), "basin_rest_", near=_pct(is_rest[:, near].mean()) if is_rest.any() else "",
                    r_dark=r_dark, far=_pct(is_rest[:, ~near].mean()) if is_rest.any() else "")
        moving = ~is_rest
        neighbours = ""
        if moving.any():
            same = (basin.which[1:, :] == basin.which[:-1, :]) & moving[1:, :] & moving[:-1, :]
            pairs = moving[1:, :] & moving[:-1, :]
            neighbours = render("basin_neighbours_", same=_pct(same.sum() / max(pairs.sum(), 1)))
        rm = B["rmap"]
        kinds = rm.kind.ravel().tolist()
        per = rm.kind == "periodic"
        X, Y = np.meshgrid(rm.xs, rm.ys)
        lo = (X < 0.5) & (Y < 0.4)
        hi_cells = (X > 0.5) & (Y > 0.4)
        lam = np.array([x.exponent for x in B["lam"]])
        vals = B["lam_values"]
        hi = vals > 0.5
        Kv, K = B["K_values"], B["K"]
        weak = []
        for v, x in zip(vals, B["lam"]):
            j = int(np.argmin(np.abs(Kv - v)))
            if (v <= 0.5 and x.regime is not None and x.regime.kind == "chaotic"
                    and x.exponent - 3 * x.stderr > 0 and K[j] < 0.5):
                weak.append((v, x.exponent))
        ens = self.diagrams["7-ensemble"]["main"]
        mixed = np.mean([len({r.regime.kind for r in row}) > 1 for row in ens.runs])
        cont = self.diagrams["17-continuation"]["main"]
        main = self.diagrams["17"]["main"]
        return render(
            "beyond", cfg=self.cfg, n_outcomes=len(cat.regimes), outcomes=outcomes, rest=rest,
            neighbours=neighbours, basin_fig=self._link("basin_I0.47.png"),
            periodic=_pct(kinds.count("periodic") / len(kinds)),
            chaotic=_pct(kinds.count("chaotic") / len(kinds)),
            rest_cells=_pct(kinds.count("rest") / len(kinds)), lo=_pct(per[lo].mean()),
            hi=_pct(per[hi_cells].mean()), map_fig=self._link("regime_map_I_C0.png"),
            neg=_pct(np.mean(lam[~hi] < 0)), pos=_pct(np.mean(lam[hi] > 0)),
            weak=_opt(weak, "weak_chaos_", n=len(weak), v=weak[0][0] if weak else 0.0,
                      lam=weak[0][1] if weak else 0.0),
            lyap_fig=self._link("lyapunov_I.png"), n_values=ens.values.size, starts=ens.starts,
            mixed=_pct(mixed), ens_fig=self._link("fig07b_bifurcation_I_ensemble.png"),
            rest0=_pct(np.mean([row[0].regime.kind == "rest" for row in main.runs])),
            rest_cont=_pct(np.mean([row[0].regime.kind == "rest" for row in cont.runs])),
            cont_fig=self._link("fig17b_bifurcation_n1_continuation.png"))

    def _rk4_section(self) -> str:
        if not self.rk4:
            return render("rk4_skipped")
        r47, r51 = self.rk4[0.47]["regime"], self.rk4[0.51]["regime"]
        cat = self.examples[("I", 0.47)]["catalogue"]
        known = next((cat.name(i) for i, g in enumerate(cat.regimes) if same_attractor(g, r47)),
                     None)
        return render("rk4", r47=r47, r51=r51, wb=self.rk4["window"],
                      heights=_opt(r47.kind == "periodic", "rk4_heights_",
                                   heights=_heights(r47.apex_heights)),
                      known=render("rk4_known_" if known else "rk4_unknown_"))

    def _why_section(self) -> str:
        multi = []
        for _, param, vp, vc, _ in PAPER_EXAMPLES:
            for v in (vp, vc):
                if len(self.examples[(param, v)]["catalogue"].regimes) > 1:
                    multi.append(f"{param} = {v:g}")
        n1d = self.diagrams["17"]["main"]
        n1_rest = [v for v, row in zip(n1d.values, n1d.runs) if row[0].regime.kind == "rest"]
        rpd = self.diagrams["27"]["main"]
        rp_rest = [v for v, row in zip(rpd.values, rpd.runs) if row[0].regime.kind == "rest"]
        return render(
            "why", cfg=self.cfg, n_multi=len(multi), n_points=2 * len(PAPER_EXAMPLES),
            multi=", ".join(multi),
            n1_rest=_opt(n1_rest, "why_n1_rest_", n=len(n1_rest), n_values=n1d.values.size,
                         v_max=max(n1_rest, default=0.0),
                         r_dark=dark_equilibrium_radius(n1d.base.replace(n1=0.57))),
            rp_rest=_opt(rp_rest, "why_rp_rest_", n=len(rp_rest), n_values=rpd.values.size,
                         v_max=max(rp_rest, default=0.0), r_lit=lit_equilibrium_radius(rpd.base)))

    def _speed_section(self, total: float) -> str:
        rows, subs = [], []
        for row in self.timings:  # parts of a stage are timed before the stage ends
            if row[0].startswith("  "):
                subs.append(row)
            else:
                rows += [row] + subs
                subs = []
        lines = []
        for name, dt, cpu, load in rows + subs:
            name = render("speed_sub_", name=name.strip()) if name.startswith("  ") else name
            lines.append(render("speed_row", name=name, wall=dt, load=load,
                                cpu="-" if not math.isfinite(cpu) else render("cpu_seconds_", cpu=cpu)))
        cpu_total = sum(c for name, _, c, _ in self.timings
                        if not name.startswith("  ") and math.isfinite(c)
                        and not name.startswith("standalone"))
        d7 = self.diagrams["7"]
        standalone = _opt(self.standalone, "standalone_", rows="\n".join(
            render("standalone_row", cmd=cmd, wall=dt, load=load)
            for cmd, dt, load in self.standalone))
        return render("speed", cpus=os.cpu_count(), rows="\n".join(lines), total=total,
                      cpu_total=cpu_total, minutes=cpu_total / 2 / 60, cfg=self.cfg,
                      fig7_time=d7["time"], from_cache=_opt(d7["cached"], "from_cache_"),
                      standalone=standalone)
