"""The long-horizon stage of the reproduction: the paper's statements judged at t = 50 000.

:func:`run_stage` runs the example points (Figs. 3, 6, ..., 26; Fig. 3's I = 0.47 is also the
energy balance's) as ensembles of long runs, and the bifurcation diagrams of a few figures with
one long run per value; it writes the survival figure and the diagrams. :func:`write_section`
turns the result into the report's section (used by ``lce-jump reproduce --transients`` and by
``lce-jump transients``, :mod:`lce_jump_env.cli.transients`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .paper import PAPER_CLAIMS, PAPER_DIAGRAMS, PAPER_EXAMPLES, _pct, _short, claim_verdict
from ..analysis.transients import LongSettings, as_bifurcation, point_transients
from .common import load_average as _load

#: Diagrams re-run to the long horizon by default.
DIAGRAMS = ("7", "15", "23")
SHORT = 5000.0  # the paper's horizon (and the reproduction's t_end)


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


def _verdict(pt, expect: str, npts, horizon: float, fit) -> dict[str, Any]:
    """The verdict of one example statement at the long horizon."""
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
    if expect == "periodic":
        any_l = float(np.mean([g.kind == "periodic" for g in reg_l]))
        if f_l >= 0.5:
            verdict, why = "agrees", ""
        elif any_l > 0:
            verdict = "partly"
            why = (f"{_pct(any_l)} periodic, {_pct(f_l)} with the paper's {npts} heights"
                   if npts else f"{_pct(any_l)} periodic")
        else:
            verdict, why = "differs", "no start periodic: " + ", ".join(
                sorted({g.kind for g in reg_l}))
    else:
        if f_l >= 0.5:
            verdict = "agrees"
            why = f"{_pct(f_l)} of the starts still chaotic at t = {horizon:g}"
            if fit.n_events == 0:
                why += " (none settled after t = 5000: persistent on this horizon)"
            else:
                why += f"; the rest escaped ({life})"
        elif f_s > f_l:
            verdict = "partly"
            why = (f"transient chaos: chaotic {_pct(f_s)} at t = {SHORT:g}, {_pct(f_l)} at "
                   f"t = {horizon:g}; the paper likely saw the transient ({life})")
        elif f_l > 0:
            verdict = "partly"
            why = f"multistable: {_pct(f_l)} chaotic at t = {horizon:g}"
        else:
            verdict, why = "differs", "no start chaotic: " + ", ".join(
                sorted({g.kind for g in reg_l}))
    return dict(verdict=verdict, why=why, frac_short=f_s, frac_long=f_l)


def _lifetime_text(fit) -> str:
    if fit.n == 0:
        return "no start unsettled at t = 5000"
    lo, hi = fit.lifetime_interval
    if fit.n_events == 0:
        return (f"mean lifetime > {lo:,.0f} (95%), none of {fit.n} settled by "
                f"{fit.horizon:g}").replace(",", " ")
    hi_t = "inf" if not math.isfinite(hi) else f"{hi:,.0f}".replace(",", " ")
    exp = ""
    if math.isfinite(fit.ks_p):
        exp = ", exponential" if fit.ks_p >= 0.05 else f", not exponential (KS p = {fit.ks_p:.2f})"
    return (f"mean lifetime {fit.lifetime:,.0f} [{lo:,.0f}, {hi_t}]".replace(",", " ")
            + f" from {fit.n_events} of {fit.n} escapes{exp}")


def _labels(regs) -> str:
    n = len(regs)
    counts: dict[str, int] = {}
    for g in regs:
        k = _short(g)
        counts[k] = counts.get(k, 0) + 1
    items = sorted(counts.items(), key=lambda kv: -kv[1])
    parts = [f"{k} {c / n:.0%}" for k, c in items[:3]]
    rest = sum(c for _, c in items[3:])
    if rest:
        parts.append(f"{len(items) - 3} other {rest / n:.0%}")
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
    text = (f"Judged at t = {H:g} instead ([the long horizon](#the-long-horizon-transient-"
            f"chaos-t--{H:g}), 29 of the statements): {v.count('agrees')} agree, "
            f"{v.count('partly')} agree in part, {v.count('differs')} differ.")
    if len(v) != 29:
        text = text.replace("29 of the statements", f"{len(v)} of the statements")
    trans = [r for r in data["examples"] if r["why"].startswith("transient")]
    if trans:
        parts = []
        for r in trans:
            f = r["fit"]
            lo, hi = f.lifetime_interval
            parts.append(f"{r['param']} = {r['value']:g} (chaotic {_pct(r['frac_short'])} at "
                         f"t = 5000, {_pct(r['frac_long'])} at {H:g}; mean lifetime "
                         f"{f.lifetime:.0f} [{lo:.0f}, {hi:.0f}])")
        text += (f" The chaos the paper reports holds only as a transient at "
                 f"{', '.join(parts)}.")
    flips = [(fig, c) for fig, d in data["diagrams"].items() for c in d["claims"]
             if c["short"]["verdict"] != c["long"]["verdict"]]
    for fig, c in flips:
        text += (f" Fig. {fig} ({c['words']}): {c['short']['verdict']} at t = 5000, "
                 f"{c['long']['verdict']} at t = {H:g} (chaotic {_pct(c['short']['chaotic'])} "
                 f"-> {_pct(c['long']['chaotic'])} of the values).")
    persistent = []
    for r in data["examples"]:
        f = r["fit"]
        if f.n > 0 and f.n_events == 0:
            share = r["point"].unsettled(H)
            persistent.append(f"{r['param']} = {r['value']:g}"
                              + ("" if share == 1 else f" ({_pct(share)} of the starts)"))
    if persistent:
        text += (f" No start unsettled at t = 5000 settles by t = {H:g} at "
                 f"{', '.join(persistent)}: chaos persistent on this horizon.")
    return text


def write_section(w: Callable[[str], None], data: dict[str, Any], link: Callable[[str], str],
                  short_verdicts: dict[tuple[str, float], str] | None = None,
                  command: str = "lce-jump reproduce --transients") -> None:
    """Write the report's long-horizon section with ``w`` (one line per call)."""
    st: LongSettings = data["settings"]
    H = st.horizon
    Hs = f"{H:g}"
    rows = data["examples"]
    v = verdicts(data)
    n_trans = sum(1 for r in rows if r["why"].startswith("transient"))
    w(f"## The long horizon: transient chaos (t = {Hs})")
    w("")
    w(f"Generated by `{command}`. Every run of this section goes on from t = 0 until it has "
      f"settled on a periodic orbit (its section repeating to {st.converge_tol:g} over "
      f"max(8k, 32) points) or the beating has died, or until t = {Hs}; with the integrator's "
      "step memory carried across its segments (`event_integrate_resumable`) each run is the "
      "uninterrupted run, and its regime at t = 5000 and at t = "
      f"{Hs} is read from the same run, on the {st.window:g} time units before each (as the "
      "tables above read t = 3000-5000). The t = 5000 columns here come from these runs: the "
      "same starts as the tables above, integrated without restarts, so single runs can end "
      "elsewhere than above while the fractions agree within their sampling error. A start's "
      f"*settle time* is the first maximum of r from which its section repeats with its final "
      f"period to {st.tol:g} to the end (its last light switch if the beating died); the "
      "*survival* of the chaos is the fraction of starts not yet settled against t (the classifier reads a lock as "
      "periodic only max(4k, 16) beats later, so a start that settles just before t = 5000 is "
      "still chaotic in the t = 5000 column). Where "
      "starts settle after t = 5000, their escape rate kappa is the censored maximum-likelihood "
      "rate of the starts unsettled at t = 5000 (a Poisson count over their time at risk, 95% "
      "chi-square interval), the mean lifetime 1/kappa; *exponential* when a parametric "
      "bootstrap of the Kolmogorov-Smirnov distance gives p >= 0.05. Chaos that outlasts "
      f"t = {Hs} without any start settling is called persistent on this horizon. "
      f"rtol = atol = {st.rtol:g} only.")
    w("")
    w(f"**{len(v)} statements judged at t = {Hs}: {v.count('agrees')} agree, "
      f"{v.count('partly')} agree in part, {v.count('differs')} differ**; "
      f"{n_trans} statement{'s' if n_trans != 1 else ''} of chaos "
      f"hold{'s' if n_trans == 1 else ''} only as a transient.")
    w("")
    w("### The example points")
    w("")
    head = "| Fig. | value | the paper | "
    if short_verdicts:
        head += "verdict at t = 5000 (above) | "
    w(head + f"{data['starts']} starts at t = 5000 | at t = {Hs} | unsettled at 5000 / {Hs} | "
      f"settle times (median, max) | verdict at t = {Hs} |")
    w("|---" * (9 if short_verdicts else 8) + "|")
    for r in rows:
        pt = r["point"]
        paper = (f"periodic, {r['npts']} points" if r["expect"] == "periodic" and r["npts"] else
                 r["expect"])
        ts = pt.settle_times
        fin = ts[np.isfinite(ts)]
        times = (f"{np.median(fin):.0f}, {fin.max():.0f}" if fin.size else "-")
        if fin.size < ts.size:
            times += f" ({ts.size - fin.size} never)"
        n_bound = sum(x.settle_bound for x in pt.runs)
        if n_bound:
            times += f" ({n_bound} upper bounds)"
        cells = [str(r["fig"]), f"{r['param']} = {r['value']:g}", paper]
        if short_verdicts:
            cells.append(short_verdicts.get((r["param"], r["value"]), "-"))
        cells += [_labels(pt.regimes(SHORT)), _labels(pt.regimes(H)),
                  f"{_pct(pt.unsettled(SHORT))} / {_pct(pt.unsettled(H))}", times,
                  f"**{r['verdict']}**{': ' + r['why'] if r['why'] else ''}"]
        w("| " + " | ".join(cells) + " |")
    w("")
    if "survival_figure" in data:
        w(f"![survival]({link(data['survival_figure'])})")
        w("")
    fits = [r for r in rows if r["fit"].n > 0]
    if fits:
        w("Escape of the chaos after t = 5000, per point with starts unsettled there:")
        w("")
        w("| point | unsettled at 5000 | settled by " + Hs + " | kappa (per unit time) | "
          "95% interval | mean lifetime | KS p |")
        w("|---|---|---|---|---|---|---|")
        for r in fits:
            f = r["fit"]
            lo, hi = f.lifetime_interval
            ks = "-" if not math.isfinite(f.ks_p) else f"{f.ks_p:.2f}"
            life = (f"> {lo:.0f}" if f.n_events == 0 else
                    f"{f.lifetime:.0f} [{lo:.0f}, {'inf' if not math.isfinite(hi) else f'{hi:.0f}'}]")
            w(f"| {r['param']} = {r['value']:g} | {f.n} | {f.n_events} | {f.kappa:.2e} | "
              f"{f.lo:.2e} - {f.hi:.2e} | {life} | {ks} |")
        w("")
    if data["diagrams"]:
        w("### The bifurcation diagrams at the long horizon")
        w("")
        w(f"{data['num']} values per diagram, one long run per value from the default start; "
          f"green marks: values chaotic at t = 5000 that have settled by t = {Hs}; red: "
          f"periodic at t = 5000 and not at t = {Hs}. The verdict rules are those of the "
          "diagrams above.")
        w("")
        w(f"| Fig. | interval | the paper says | periodic / chaotic / rest at t = 5000 | "
          f"at t = {Hs} | verdict at 5000 / {Hs} |")
        w("|---|---|---|---|---|---|")
        for fig, d in data["diagrams"].items():
            for c in d["claims"]:
                s, l_ = c["short"], c["long"]
                w(f"| {fig} | {d['param']} {c['a']:g}-{c['b']:g} | {c['words']} | "
                  f"{_pct(s['periodic'])} / {_pct(s['chaotic'])} / {_pct(s['rest'])} | "
                  f"{_pct(l_['periodic'])} / {_pct(l_['chaotic'])} / {_pct(l_['rest'])} | "
                  f"{s['verdict']} / **{l_['verdict']}** |")
        w("")
        for fig, d in data["diagrams"].items():
            w(f"* Fig. {fig}: {d['chaotic_short']} of {len(d['runs'])} values chaotic at "
              f"t = 5000, {d['chaotic_long']} at t = {Hs}; {d['settled']} settle after 5000, "
              f"{d['lost']} periodic at 5000 are not at {Hs}.")
        w("")
        for fig, d in data["diagrams"].items():
            w(f"![Fig. {fig} at t = {Hs}]({link(d['figure'])})")
        w("")
    te, ce = data["examples_time"]
    w(f"Cost on this machine: the example points' {len(rows) * data['starts']} long runs "
      f"{te:.0f} s wall ({ce:.0f} s CPU)"
      + (f", the diagrams' {sum(len(d['runs']) for d in data['diagrams'].values())} long runs "
         f"{data['diagrams_time'][0]:.0f} s wall ({data['diagrams_time'][1]:.0f} s CPU)"
         if data["diagrams"] else "")
      + f"; load average {_load():.1f} at the end.")
    w("")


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
