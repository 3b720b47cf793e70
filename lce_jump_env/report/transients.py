"""The long-horizon stage of the reproduction: the paper's statements judged at t = 50 000.

:func:`run_stage` runs the example points (Figs. 3, 6, ..., 26; Fig. 3's I = 0.47 is also the
energy balance's) as ensembles of long runs, and the bifurcation diagrams of a few figures with
one long run per value; it writes the survival figure and the diagrams. :func:`write_section`
turns the result into the report's section, used by ``lce-jump reproduce --transients`` and by
``lce-jump transients`` (:mod:`lce_jump_env.cli.transients`); its prose and tables are the
template ``templates/transients.md``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .paper import PAPER_CLAIMS, PAPER_DIAGRAMS, PAPER_EXAMPLES, _pct, _short, claim_verdict
from ..analysis.transients import LongSettings, as_bifurcation, point_transients
from .common import Template
from .common import load_average as _load

#: Diagrams re-run to the long horizon by default.
DIAGRAMS = ("7", "15", "23")
SHORT = 5000.0  # the paper's horizon (and the reproduction's t_end)
#: the prose and tables of the section (templates/transients.md)
T = Template("transients.md")


def run_stage(out: Path, *, horizon: float = 50000.0, starts: int = 32, eps: float = 1e-9,
              num: int = 201, diagrams=DIAGRAMS, rtol: float = 1e-10, progress: bool = True,
              log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the long-horizon ensembles and diagrams; write the figures into ``out``."""
    from ..analysis.plots import plot_survival, plot_transient_diagram

    st = LongSettings(horizon=horizon, checkpoints=(SHORT, horizon), rtol=rtol, atol=rtol)
    data: dict[str, Any] = dict(settings=st, starts=starts, eps=eps, num=num, figures=[])
    points = [(param, v) for _, param, vp, vc, _ in PAPER_EXAMPLES for v in (vp, vc)]
    t0 = time.perf_counter()
    c0 = time.process_time()
    pts = point_transients(points, starts=starts, eps=eps, settings=st, progress=progress)
    data["examples_time"] = (time.perf_counter() - t0, time.process_time() - c0)
    log(f"    long runs of the example points: {data['examples_time'][0]:.1f} s")
    rows = []
    for fig, param, vp, vc, npts in PAPER_EXAMPLES:
        for v, expect in ((vp, "periodic"), (vc, "chaotic")):
            pt = pts[points.index((param, v))]
            fit = pt.fit(SHORT)
            rows.append(dict(fig=fig, param=param, value=v, expect=expect, npts=npts, point=pt,
                             fit=fit, **_verdict(pt, expect, npts, horizon, fit)))
    data["examples"] = rows
    curves = [dict(label=f"{r['param']} = {r['value']:g}", times=r["point"].settle_times,
                   fit=r["fit"]) for r in rows if r["point"].unsettled(SHORT) > 0]
    if curves:
        name = "transients_survival.png"
        plot_survival(curves, horizon, out / name, mark=SHORT,
                      title=f"Chaos outliving t: {starts} starts per point, rtol = {rtol:g} "
                            f"(dotted: exponential fit from t = {SHORT:g})")
        data["figures"].append(name)
        data["survival_figure"] = name
    # the diagrams
    data["diagrams"] = {}
    t1 = time.perf_counter()
    c1 = time.process_time()
    for fig, param, a, b in PAPER_DIAGRAMS:
        if fig not in diagrams:
            continue
        values = np.linspace(a, b, num)
        dp = point_transients([(param, float(x)) for x in values], starts=1, settings=st,
                              progress=progress)
        runs = [p.runs[0] for p in dp]
        name = f"fig{fig.zfill(2)}_bifurcation_{param}_t{horizon:g}.png"
        plot_transient_diagram(param, values, runs, SHORT, horizon, out / name,
                               title=f"Fig. {fig} at t = {horizon:g}: {param} = {a:g}-{b:g}, "
                                     f"default start, rtol = {rtol:g}")
        data["figures"].append(name)
        short = np.array([r.at[SHORT].kind for r in runs])
        long_ = np.array([r.at[horizon].kind for r in runs])
        claims = []
        for cf, kind, ca, cb, words in PAPER_CLAIMS:
            if cf != fig:
                continue
            claims.append(dict(fig=cf, kind=kind, a=ca, b=cb, words=words,
                               short=_claim(as_bifurcation(param, values, runs, SHORT), kind, ca, cb),
                               long=_claim(as_bifurcation(param, values, runs, horizon), kind, ca,
                                           cb)))
        data["diagrams"][fig] = dict(
            param=param, a=a, b=b, figure=name, values=values, runs=runs, claims=claims,
            settled=int(np.sum((short == "chaotic") & (long_ != "chaotic"))),
            lost=int(np.sum((short == "periodic") & (long_ != "periodic"))),
            chaotic_short=int(np.sum(short == "chaotic")),
            chaotic_long=int(np.sum(long_ == "chaotic")))
    data["diagrams_time"] = (time.perf_counter() - t1, time.process_time() - c1)
    log(f"    long runs of the diagrams: {data['diagrams_time'][0]:.1f} s")
    return data


def _claim(res, kind, a, b):
    return claim_verdict(res, kind, a, b)


def _thousands(x: float) -> str:
    """``x`` rounded, with spaces between the thousands (12 345)."""
    return f"{x:,.0f}".replace(",", " ")


def _verdict(pt, expect: str, npts, horizon: float, fit) -> dict[str, Any]:
    """The verdict of one example statement at the long horizon (``transient``: the paper's
    chaos holds only as a transient)."""
    reg_s = pt.regimes(SHORT)
    reg_l = pt.regimes(horizon)
    if expect == "periodic":
        def pred(g):
            return g.kind == "periodic" and (npts is None or g.distinct_heights == npts)
    else:
        def pred(g):
            return g.kind == "chaotic"
    f_s = float(np.mean([pred(g) for g in reg_s]))
    f_l = float(np.mean([pred(g) for g in reg_l]))
    life = _lifetime_text(fit)
    transient = False
    no_start = T.render("why_no_start_", expect=expect, kinds=", ".join(sorted({g.kind for g in reg_l})))
    if expect == "periodic":
        any_l = float(np.mean([g.kind == "periodic" for g in reg_l]))
        if f_l >= 0.5:
            verdict, why = "agrees", ""
        elif any_l > 0:
            verdict = "partly"
            why = (T.render("why_periodic_heights_", any=_pct(any_l), heights=_pct(f_l), npts=npts)
                   if npts else T.render("why_periodic_", any=_pct(any_l)))
        else:
            verdict, why = "differs", no_start
    else:
        if f_l >= 0.5:
            verdict = "agrees"
            why = T.render("why_still_chaotic_", share=_pct(f_l), H=horizon,
                           rest=T.render("why_persistent_") if fit.n_events == 0
                           else T.render("why_escaped_", life=life))
        elif f_s > f_l:
            verdict, transient = "partly", True
            why = T.render("why_transient_", short=_pct(f_s), SHORT=SHORT, long=_pct(f_l),
                           H=horizon, life=life)
        elif f_l > 0:
            verdict = "partly"
            why = T.render("why_multistable_", share=_pct(f_l), H=horizon)
        else:
            verdict, why = "differs", no_start
    return dict(verdict=verdict, why=why, frac_short=f_s, frac_long=f_l, transient=transient)


def _lifetime_text(fit) -> str:
    if fit.n == 0:
        return T.render("lifetime_none_")
    lo, hi = fit.lifetime_interval
    if fit.n_events == 0:
        return T.render("lifetime_censored_", lo=_thousands(lo), n=fit.n, horizon=fit.horizon)
    exp = ""
    if math.isfinite(fit.ks_p):
        exp = (T.render("lifetime_exponential_") if fit.ks_p >= 0.05
               else T.render("lifetime_not_exponential_", ks_p=fit.ks_p))
    return T.render("lifetime_", lifetime=_thousands(fit.lifetime), lo=_thousands(lo),
                    hi="inf" if not math.isfinite(hi) else _thousands(hi),
                    n_events=fit.n_events, n=fit.n, exp=exp)


def _labels(regs) -> str:
    n = len(regs)
    counts: dict[str, int] = {}
    for g in regs:
        k = _short(g)
        counts[k] = counts.get(k, 0) + 1
    items = sorted(counts.items(), key=lambda kv: -kv[1])
    parts = [T.render("labels_part_", label=k, share=c / n) for k, c in items[:3]]
    rest = sum(c for _, c in items[3:])
    if rest:
        parts.append(T.render("labels_other_", n=len(items) - 3, share=rest / n))
    return "; ".join(parts)


def verdicts(data: dict[str, Any]) -> list[str]:
    """The long-horizon verdicts: every example statement and every re-run diagram claim."""
    out = [r["verdict"] for r in data["examples"]]
    for d in data["diagrams"].values():
        out += [c["long"]["verdict"] for c in d["claims"]]
    return out


def summary_text(data: dict[str, Any]) -> str:
    """One paragraph for the report's summary: the verdicts at the long horizon and what
    changed since t = 5000."""
    H = data["settings"].horizon
    v = verdicts(data)
    points = []
    for r in data["examples"]:
        if r["transient"]:
            lo, hi = r["fit"].lifetime_interval
            points.append(T.render("summary_transient_point_", param=r["param"], value=r["value"],
                                   short=_pct(r["frac_short"]), long=_pct(r["frac_long"]), H=H,
                                   fit=r["fit"], lo=lo, hi=hi))
    flips = "".join(
        T.render("summary_flip_", fig=fig, words=c["words"], short=c["short"]["verdict"],
                 long=c["long"]["verdict"], H=H, c_short=_pct(c["short"]["chaotic"]),
                 c_long=_pct(c["long"]["chaotic"]))
        for fig, d in data["diagrams"].items() for c in d["claims"]
        if c["short"]["verdict"] != c["long"]["verdict"])
    persistent = []
    for r in data["examples"]:
        f = r["fit"]
        if f.n > 0 and f.n_events == 0:
            share = r["point"].unsettled(H)
            persistent.append(f"{r['param']} = {r['value']:g}"
                              + T.opt(share != 1, "persistent_share_", share=_pct(share)))
    return T.render("summary", H=H, n=len(v), agree=v.count("agrees"),
                    partly=v.count("partly"), differs=v.count("differs"),
                    transient=T.opt(points, "summary_transient_", points=", ".join(points)),
                    flips=flips,
                    persistent=T.opt(persistent, "summary_persistent_", H=H,
                                     points=", ".join(persistent)))


def write_section(w: Callable[[str], None], data: dict[str, Any], link: Callable[[str], str],
                  short_verdicts: dict[tuple[str, float], str] | None = None,
                  command: str = "lce-jump reproduce --transients") -> None:
    """Write the report's long-horizon section with ``w`` (one line per call)."""
    st: LongSettings = data["settings"]
    H = st.horizon
    rows = data["examples"]
    v = verdicts(data)
    n_trans = sum(1 for r in rows if r["transient"])
    lines = []
    for r in rows:
        pt = r["point"]
        paper = (T.render("paper_periodic_points_", npts=r["npts"])
                 if r["expect"] == "periodic" and r["npts"] else r["expect"])
        ts = pt.settle_times
        fin = ts[np.isfinite(ts)]
        times = T.render("times_", median=np.median(fin), max=fin.max()) if fin.size else "-"
        times += T.opt(fin.size < ts.size, "times_never_", n=ts.size - fin.size)
        n_bound = sum(x.settle_bound for x in pt.runs)
        times += T.opt(n_bound, "times_bounds_", n=n_bound)
        short = T.opt(short_verdicts, "short_cell_", verdict=(short_verdicts or {}).get(
            (r["param"], r["value"]), "-"))
        lines.append(T.render(
            "example_row", fig=r["fig"], param=r["param"], value=r["value"], paper=paper,
            short=short, at_short=_labels(pt.regimes(SHORT)), at_long=_labels(pt.regimes(H)),
            unsettled_short=_pct(pt.unsettled(SHORT)), unsettled_long=_pct(pt.unsettled(H)),
            times=times, verdict=r["verdict"], why=T.opt(r["why"], "why_", why=r["why"])))
    text = [T.render(
        "section", H=H, command=command, st=st, n=len(v), agree=v.count("agrees"),
        partly=v.count("partly"), differs=v.count("differs"),
        transients=T.render("transient_one_" if n_trans == 1 else "transient_many_", n=n_trans),
        short_head=T.opt(short_verdicts, "short_head_"), starts=data["starts"],
        rule="|---" * (9 if short_verdicts else 8) + "|", rows="\n".join(lines))]
    if "survival_figure" in data:
        text.append(T.render("survival", link=link(data["survival_figure"])))
    fits = [r for r in rows if r["fit"].n > 0]
    if fits:
        esc = []
        for r in fits:
            f = r["fit"]
            lo, hi = f.lifetime_interval
            life = (T.render("escape_life_censored_", lo=lo) if f.n_events == 0 else
                    T.render("escape_life_", fit=f, lo=lo,
                             hi="inf" if not math.isfinite(hi) else f"{hi:.0f}"))
            esc.append(T.render("escape_row", param=r["param"], value=r["value"], fit=f,
                                life=life, ks="-" if not math.isfinite(f.ks_p) else f"{f.ks_p:.2f}"))
        text.append(T.render("escape", H=H, rows="\n".join(esc)))
    if data["diagrams"]:
        items = data["diagrams"].items()
        text.append(T.render(
            "diagrams", num=data["num"], H=H,
            rows="\n".join(T.render(
                "diagram_row", fig=fig, param=d["param"], a=c["a"], b=c["b"], words=c["words"],
                s_periodic=_pct(c["short"]["periodic"]), s_chaotic=_pct(c["short"]["chaotic"]),
                s_rest=_pct(c["short"]["rest"]), l_periodic=_pct(c["long"]["periodic"]),
                l_chaotic=_pct(c["long"]["chaotic"]), l_rest=_pct(c["long"]["rest"]),
                s_verdict=c["short"]["verdict"], l_verdict=c["long"]["verdict"])
                for fig, d in items for c in d["claims"]),
            bullets="\n".join(T.render(
                "diagram_bullet", fig=fig, chaotic_short=d["chaotic_short"], n=len(d["runs"]),
                chaotic_long=d["chaotic_long"], H=H, settled=d["settled"], lost=d["lost"])
                for fig, d in items),
            figures="\n".join(T.render("diagram_figure", fig=fig, H=H, link=link(d["figure"]))
                               for fig, d in items)))
    te, ce = data["examples_time"]
    text.append(T.render(
        "cost", n_runs=len(rows) * data["starts"], wall=te, cpu=ce, load=_load(),
        diagrams=T.opt(data["diagrams"], "cost_diagrams_",
                       n_runs=sum(len(d["runs"]) for d in data["diagrams"].values()),
                       wall=(data.get("diagrams_time") or (0, 0))[0],
                       cpu=(data.get("diagrams_time") or (0, 0))[1])))
    for block in text:
        for line in block.split("\n"):
            w(line)


def to_json(data: dict[str, Any], runs: bool = True) -> dict[str, Any]:
    """A JSON-able summary: the fits, verdicts and settle times, and with ``runs`` every run's
    regimes (at every segment end) too."""
    from dataclasses import asdict

    ex = []
    for r in data["examples"]:
        ex.append(dict(fig=r["fig"], param=r["param"], value=r["value"], paper=r["expect"],
                       verdict=r["verdict"], why=r["why"], fraction_5000=r["frac_short"],
                       fraction_long=r["frac_long"], fit=r["fit"].to_dict(),
                       settle_times=[x.settle_time if x.settled else None
                                     for x in r["point"].runs],
                       **(dict(runs=[x.to_dict() for x in r["point"].runs]) if runs else {})))
    dg = {fig: dict(param=d["param"], values=d["values"].tolist(), claims=d["claims"],
                    settle_times=[x.settle_time if x.settled else None for x in d["runs"]],
                    kinds={f"{k:g}": [x.at[k].kind for x in d["runs"]] for k in sorted(d["runs"][0].at)})
          for fig, d in data["diagrams"].items()}
    return dict(settings=asdict(data["settings"]), starts=data["starts"], eps=data["eps"],
                examples=ex, diagrams=dg, examples_time=data["examples_time"],
                diagrams_time=data.get("diagrams_time"))
