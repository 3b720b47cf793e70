"""Plots in the paper's forms (matplotlib is imported lazily: an optional dependency).

* :func:`plot_time_history` -- y (with the contact level r), r and phi against time;
* :func:`plot_example_pair` -- the paper's six-panel figures (Figs. 3, 6, 8, ..., 26): time
  history, phase diagram (y against ydot) and Poincare map for two parameter values;
* :func:`plot_bifurcation` -- a bifurcation diagram, all starts of an ensemble in one diagram;
* :func:`plot_mechanism` and :func:`plot_force_loops` -- Figs. 4 and 5: cis fraction and radius
  against time, Hertz and air-damping forces against the displacement;
* :func:`plot_basin`, :func:`plot_regime_map`, :func:`plot_lyapunov_curve`,
  :func:`plot_window_work` -- beyond the paper.

Every function returns the figure and writes it to ``path`` when given (then closes it).
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..simulate import Trajectory
    from .sweeps import BasinResult, BifurcationResult, RegimeMapResult

__all__ = [
    "plot_time_history",
    "plot_example_pair",
    "plot_bifurcation",
    "plot_mechanism",
    "plot_force_loops",
    "plot_basin",
    "plot_regime_map",
    "plot_lyapunov_curve",
    "plot_window_work",
    "plot_survival",
    "plot_transient_diagram",
    "PARAM_LABELS",
]

#: Axis labels of the parameters (the paper's symbols).
PARAM_LABELS = {
    "C0": r"$C_0$", "V_L": r"$\bar V_L$", "P_ext": r"$\bar P_{ext}$", "beta": r"$\bar\beta$",
    "n1": r"$\bar n_1$", "rho_L": r"$\bar\rho_L$", "alpha": r"$\bar\alpha$", "E": r"$\bar E$",
    "g": r"$\bar g$", "R_p": r"$\bar R_p$", "I": r"$\bar I$",
}

# Small, compressible PNGs: the committed figures stay well under 150 kB each.
_DPI = 100


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # pragma: no cover
        raise ImportError("plotting needs matplotlib: pip install 'lce_jump_env[plot]'") from None
    return plt


def _finish(fig, path: str | Path | None, dpi: int = _DPI):
    """Write ``fig`` to ``path`` (PNGs reduced to a 128-colour palette, no dithering: a third of
    the size, and the committed figures stay small) and close it."""
    if path is not None:
        plt = _pyplot()
        if str(path).lower().endswith(".png"):
            try:
                from PIL import Image
            except ImportError:  # pragma: no cover
                fig.savefig(path, dpi=dpi)
            else:
                buf = io.BytesIO()
                fig.savefig(buf, format="png", dpi=dpi)
                buf.seek(0)
                with Image.open(buf) as im:
                    im.convert("RGB").quantize(colors=128, dither=Image.Dither.NONE).save(
                        path, optimize=True)
        else:
            fig.savefig(path, dpi=dpi)
        plt.close(fig)
    return fig


def plot_time_history(tr: "Trajectory", path: str | Path | None = None, *, window: float = 30.0):
    """Time histories of the height y (with the contact level r), the radius and phi.

    A run much longer than ``window`` (three times or more) gets a second column with its last
    ``window`` time units: over thousands of time units the r and phi panels of the whole run
    are solid bands, and the window shows the beats and the jumps themselves.
    Returns the figure; writes it to ``path`` when given.
    """
    plt = _pyplot()
    if tr.t.size == 0:
        raise ValueError("the trajectory has no time history (it was simulated with events_only=True)")
    span = float(tr.t[-1] - tr.t[0])
    zoom = window > 0 and span >= 3 * window
    cols = 2 if zoom else 1
    fig, axes = plt.subplots(3, cols, figsize=(9 + 4 * (cols - 1), 7), squeeze=False,
                             sharex="col", gridspec_kw={"width_ratios": [1.6, 1][:cols]})
    sel_all = slice(None)
    parts = [(axes[:, 0], sel_all, "whole run")]
    if zoom:
        m = tr.t >= tr.t[-1] - window
        parts.append((axes[:, 1], m, f"last {window:g} time units"))
    for ax, sel, title in parts:
        t = tr.t[sel]
        ap = tr.apex_times >= (t[0] if t.size else 0.0)
        ax[0].plot(t, tr.y[sel], lw=0.8, label="y (centre height)")
        ax[0].plot(t, tr.r[sel], lw=0.6, color="0.5", label="r (contact when y <= r)")
        ax[0].plot(tr.apex_times[ap], tr.apex_heights[ap], ".", ms=3, color="C3", label="apex")
        ax[0].set_ylabel("height y")
        ax[1].plot(t, tr.r[sel], lw=0.8)
        ax[1].axhline(tr.params.R_p, color="0.6", ls="--", lw=0.8, label="R_p")
        ax[1].set_ylabel("radius r")
        ax[2].plot(t, tr.phi[sel], lw=0.8)
        ax[2].set_ylabel("cis fraction phi")
        ax[2].set_xlabel("time t")
        if zoom:
            ax[0].set_title(title, fontsize=9)
    axes[0, -1].legend(loc="upper right", fontsize=8)
    axes[1, -1].legend(loc="upper right", fontsize=8)
    p = tr.params
    fig.suptitle(f"{tr.method}: I={p.I:g}, C0={p.C0:g}, R_p={p.R_p:g}", fontsize=10)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig


def plot_example_pair(panels: Sequence[dict[str, Any]], path: str | Path | None = None, *,
                      title: str = "", t_window: float = 150.0, phase_window: float = 300.0):
    """The paper's six-panel figure: for each of two runs, (a) time history of y, (b) phase
    diagram y against ydot over the last ``phase_window``, (c) Poincare map (y, ydot at the
    maxima of r). The time history shows the last ``t_window``.

    Each panel dict has ``tr`` (a Trajectory with a time history), ``section`` (rows ``t, y,
    ydot, ...`` of the Poincare section) and ``label`` (e.g. ``"I = 0.47: P2 (2 jumps)"``).
    """
    plt = _pyplot()
    fig, ax = plt.subplots(len(panels), 3, figsize=(10.5, 3.0 * len(panels)), squeeze=False)
    letters = "abcdefghijkl"
    for i, pan in enumerate(panels):
        tr = pan["tr"]
        sec = np.asarray(pan["section"])
        m = tr.t >= tr.t[-1] - t_window
        a = ax[i, 0]
        a.plot(tr.t[m], tr.y[m], lw=0.6, color="C0")
        a.plot(tr.t[m], tr.r[m], lw=0.5, color="0.6")
        a.set_xlabel(r"$\bar t$")
        a.set_ylabel(r"$\bar y$")
        a.set_title(f"({letters[3 * i]}) time history, {pan['label']}", fontsize=8, loc="left")
        a = ax[i, 1]
        mp = tr.t >= tr.t[-1] - phase_window
        a.plot(tr.y[mp], tr.ydot[mp], lw=0.3, color="C0", rasterized=True)
        a.set_xlabel(r"$\bar y$")
        a.set_ylabel(r"$\dot{\bar y}$")
        a.set_title(f"({letters[3 * i + 1]}) phase diagram", fontsize=8, loc="left")
        a = ax[i, 2]
        if sec.size:
            a.plot(sec[:, 1], sec[:, 2], ".", ms=2.5 if sec.shape[0] > 50 else 6, color="C3")
        a.set_xlabel(r"$\bar y$ at max $\bar r$")
        a.set_ylabel(r"$\dot{\bar y}$ at max $\bar r$")
        n_pts = pan.get("n_points")
        extra = f", {n_pts} distinct points" if n_pts else f", {sec.shape[0]} points"
        a.set_title(f"({letters[3 * i + 2]}) Poincare map{extra}", fontsize=8, loc="left")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _finish(fig, path)


_KIND_COLOURS = {"chaotic": "k", "rest": "C7", "no_jump": "C5", "failed": "r"}


def plot_bifurcation(res: "BifurcationResult", path: str | Path | None = None, *,
                     quantity: str = "apex", points: int = 150, title: str = "",
                     colour: str = "auto"):
    """Bifurcation diagram: the last ``points`` apex heights (``quantity="apex"``) or section
    heights y at the maxima of r (``"section"``) of every run against the parameter.

    ``colour="regime"`` (default) draws periodic runs in blue on top of the aperiodic ones in
    black, so periodic branches that coexist with chaos at the same value stay visible;
    ``colour="start"`` gives each start of an ensemble its own colour.
    """
    plt = _pyplot()
    if quantity not in ("apex", "section"):
        raise ValueError("quantity must be 'apex' or 'section'")
    if colour == "auto":
        colour = "regime"
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    cmap = plt.get_cmap("tab10")
    groups: dict[Any, tuple[list, list]] = {}
    for v, row in zip(res.values, res.runs):
        for j, r in enumerate(row):
            h = r.apex_tail if quantity == "apex" else r.section_tail[:, 0]
            h = h[-points:]
            if h.size == 0:
                continue
            if colour == "start":
                key = j % 10
            else:
                key = "periodic" if r.regime.kind == "periodic" else r.regime.kind
            xs, ys = groups.setdefault(key, ([], []))
            xs.append(np.full(h.size, v))
            ys.append(h)
    ens = res.starts > 1
    order = sorted(groups, key=lambda k: (k == "periodic", str(k)))
    for key in order:
        xs, ys = groups[key]
        if colour == "start":
            c, s, alpha = cmap(key), 0.8, 1.0
        elif key == "periodic":
            c, s, alpha = "C0", 2.5 if ens else 1.5, 1.0
        else:
            c, s, alpha = _KIND_COLOURS.get(key, "k"), 0.3 if ens else 0.6, 0.4 if ens else 0.8
        ax.scatter(np.concatenate(xs), np.concatenate(ys), s=s, c=[c], alpha=alpha,
                   marker="o", linewidths=0, rasterized=True)
    # mark values where the balloon came to rest (no jumps to draw)
    rest = [v for v, row in zip(res.values, res.runs) if any(r.regime.kind == "rest" for r in row)]
    if rest:
        ax.plot(rest, np.zeros(len(rest)), "|", color="C7", ms=6,
                label="beating died (rest)")
        ax.legend(loc="upper left", fontsize=7)
    ax.set_xlabel(PARAM_LABELS.get(res.param, res.param))
    ax.set_ylabel(r"apex height $\bar y$" if quantity == "apex" else r"$\bar y$ at max $\bar r$")
    if res.values.size:
        ax.set_xlim(res.values.min(), res.values.max())
    ax.set_ylim(bottom=0)
    sub = (f"{res.starts} start{'s' if res.starts > 1 else ''}"
           f"{', continuation' if res.continuation else ''}; t = {res.settings.t_end:g}, "
           f"last {points} {'apexes' if quantity == 'apex' else 'section points'} per run")
    ax.set_title((title + "\n" if title else "") + sub, fontsize=8)
    fig.tight_layout()
    return _finish(fig, path)


def _zoom_contact(ax, y, F) -> None:
    """Limit a force-displacement panel to the contacts (the force is 0 in flight)."""
    inside = F > 0
    if inside.any():
        lo, hi = y[inside].min(), y[inside].max()
        pad = 0.15 * (hi - lo) + 1e-3
        ax.set_xlim(lo - pad, hi + pad)


def plot_mechanism(tr: "Trajectory", window: tuple[float, float], path: str | Path | None = None,
                   *, title: str = "", work=None, t_shift: float = 0.0):
    """Fig. 4: (a) cis fraction and (b) radius against time over the whole trajectory, (c) Hertz
    force and (d) air resistance against the displacement y within ``window``.

    ``work`` (a :class:`~.analysis.WorkBalance`) annotates panels (c) and (d); ``t_shift`` is
    added to the times shown (to draw a stretch of an orbit in the paper's time frame).
    """
    from .energy import hertz_force

    plt = _pyplot()
    p = tr.params
    fig, ax = plt.subplots(2, 2, figsize=(9, 6))
    ax[0, 0].plot(tr.t + t_shift, tr.phi, lw=0.8)
    ax[0, 0].set_xlabel(r"$\bar t$")
    ax[0, 0].set_ylabel(r"cis fraction $\phi$")
    ax[0, 0].set_title("(a) cis number fraction", fontsize=8, loc="left")
    ax[0, 1].plot(tr.t + t_shift, tr.r, lw=0.8)
    ax[0, 1].axhline(p.R_p, color="0.6", ls="--", lw=0.8)
    ax[0, 1].set_xlabel(r"$\bar t$")
    ax[0, 1].set_ylabel(r"radius $\bar r$")
    ax[0, 1].set_title("(b) balloon radius (dashed: $R_p$)", fontsize=8, loc="left")
    m = (tr.t >= window[0]) & (tr.t <= window[1])
    F = hertz_force(tr.y[m], tr.r[m], p.E)
    ax[1, 0].plot(tr.y[m], F, lw=0.8, color="C3")
    _zoom_contact(ax[1, 0], tr.y[m], F)
    ax[1, 0].set_xlabel(r"$\bar y$")
    ax[1, 0].set_ylabel(r"Hertz force $\bar F_H$")
    ax[1, 1].plot(tr.y[m], -p.beta * tr.ydot[m], lw=0.8, color="C2")
    ax[1, 1].set_xlabel(r"$\bar y$")
    ax[1, 1].set_ylabel(r"air resistance $-\bar\beta\dot{\bar y}$")
    w = f"t = {window[0] + t_shift:g}-{window[1] + t_shift:g}"
    if work is not None:
        ax[1, 0].set_title(f"(c) {w}: net work {work.hertz_work:.3f}", fontsize=8, loc="left")
        ax[1, 1].set_title(f"(d) {w}: work -{work.damping_work:.3f}", fontsize=8, loc="left")
    else:
        ax[1, 0].set_title(f"(c) {w}", fontsize=8, loc="left")
        ax[1, 1].set_title(f"(d) {w}", fontsize=8, loc="left")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _finish(fig, path)


def plot_force_loops(items: Sequence[dict[str, Any]], path: str | Path | None = None, *,
                     title: str = ""):
    """Fig. 5: for each window, the Hertz force and the air resistance against y.

    Each item has ``tr`` (a Trajectory sampled over the window), ``window`` and ``work``.
    """
    from .energy import hertz_force

    plt = _pyplot()
    fig, ax = plt.subplots(2, len(items), figsize=(4.5 * len(items), 6), squeeze=False)
    letters = "abcdefgh"
    for j, it in enumerate(items):
        tr, (a, b), wb = it["tr"], it["window"], it["work"]
        p = tr.params
        m = (tr.t >= a) & (tr.t <= b)
        F = hertz_force(tr.y[m], tr.r[m], p.E)
        ax[0, j].plot(tr.y[m], F, lw=0.8, color="C3")
        _zoom_contact(ax[0, j], tr.y[m], F)
        ax[0, j].set_xlabel(r"$\bar y$")
        ax[0, j].set_ylabel(r"Hertz force $\bar F_H$")
        ax[0, j].set_title(f"({letters[2 * j]}) t = {a:g}-{b:g}: net work {wb.hertz_work:.3f}",
                           fontsize=8, loc="left")
        ax[1, j].plot(tr.y[m], -p.beta * tr.ydot[m], lw=0.8, color="C2")
        ax[1, j].set_xlabel(r"$\bar y$")
        ax[1, j].set_ylabel(r"air resistance $-\bar\beta\dot{\bar y}$")
        ax[1, j].set_title(f"({letters[2 * j + 1]}) t = {a:g}-{b:g}: work -{wb.damping_work:.3f}",
                           fontsize=8, loc="left")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _finish(fig, path)


def _attractor_colours(n: int, names: Sequence[str]):
    """Distinct colours for attractors; chaotic black, rest light grey, failed red."""
    plt = _pyplot()
    cmap = plt.get_cmap("tab10")
    cols, k = [], 0
    for nm in names[:n]:
        if nm.startswith("chaotic"):
            cols.append((0.0, 0.0, 0.0, 1.0))
        elif nm.startswith("rest"):
            cols.append((0.9, 0.9, 0.9, 1.0))
        elif nm.startswith("failed"):
            cols.append((1.0, 0.0, 0.0, 1.0))
        else:
            cols.append(cmap(k % 10))
            k += 1
    return cols


def plot_basin(res: "BasinResult", path: str | Path | None = None, *, title: str = "",
               max_legend: int = 9):
    """Basin-of-attraction map: colour = attractor reached from ``(y0, r0)``."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    cat = res.catalogue
    order = cat.ordered()
    shown = order[:max_legend]
    names = [cat.name(i) for i in shown]
    other = len(order) > len(shown)
    cols = _attractor_colours(len(shown), names)
    # map attractor index -> colour slot; the rarest ones share "other periodic"
    slot = np.full(len(cat.regimes) + 1, len(shown), dtype=int)
    for s, i in enumerate(shown):
        slot[i] = s
    img = np.where(res.which >= 0, slot[np.clip(res.which, 0, None)], len(shown) + 1)
    cmap = ListedColormap(cols + [(0.6, 0.4, 0.8, 1.0), (1, 1, 1, 1)])
    fig, ax = plt.subplots(figsize=(7.8, 4.6))
    dy = (res.y0[1] - res.y0[0]) / 2 if res.y0.size > 1 else 0.5
    dr = (res.r0[1] - res.r0[0]) / 2 if res.r0.size > 1 else 0.5
    ax.imshow(img, origin="lower", aspect="auto", cmap=cmap, vmin=-0.5,
              vmax=len(shown) + 1.5, interpolation="nearest",
              extent=(res.r0[0] - dr, res.r0[-1] + dr, res.y0[0] - dy, res.y0[-1] + dy))
    ax.set_xlabel(r"initial radius $\bar r_0$")
    ax.set_ylabel(r"initial height $\bar y_0$")
    n = res.which.size
    handles = [Patch(color=cols[s], label=f"{names[s]} ({cat.counts[i] / n:.0%})")
               for s, i in enumerate(shown)]
    if other:
        n_other = sum(cat.counts[i] for i in order[len(shown):])
        handles.append(Patch(color=(0.6, 0.4, 0.8), label=f"other periodic ({n_other / n:.0%})"))
    ax.legend(handles=handles, loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=7,
              frameon=False)
    p = res.params
    ax.set_title((title + "\n" if title else "") +
                 f"I = {p.I:g}; start at rest, phi0 = 0; t = {res.settings.t_end:g}, "
                 f"rtol = {res.settings.rtol:g}", fontsize=8)
    fig.tight_layout()
    return _finish(fig, path)


def plot_regime_map(res: "RegimeMapResult", path: str | Path | None = None, *, title: str = ""):
    """Two-parameter regime map: colour = period in beats (1, 2, 3, 4, 5-8, 9-32), chaotic in
    black, rest light grey, bound to the substrate (no jump) tan."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    classes = ["P1", "P2", "P3", "P4", "P5-8", "P9-32", "chaotic", "rest", "no jump", "failed"]
    cols = ["#1f77b4", "#2ca02c", "#17becf", "#ff7f0e", "#bcbd22", "#9467bd", "#000000",
            "#e6e6e6", "#c49c94", "#d62728"]
    code = np.full(res.kind.shape, 9, dtype=int)
    for (i, j), k in np.ndenumerate(res.kind):
        per = res.period[i, j]
        if k == "periodic":
            code[i, j] = {1: 0, 2: 1, 3: 2, 4: 3}.get(int(per), 4 if per <= 8 else 5)
        elif k == "chaotic":
            code[i, j] = 6
        elif k == "rest":
            code[i, j] = 7
        elif k == "no_jump":
            code[i, j] = 8
    fig, ax = plt.subplots(figsize=(7.2, 4.6))
    dx = (res.xs[1] - res.xs[0]) / 2 if res.xs.size > 1 else 0.5
    dy = (res.ys[1] - res.ys[0]) / 2 if res.ys.size > 1 else 0.5
    ax.imshow(code, origin="lower", aspect="auto", cmap=ListedColormap(cols), vmin=-0.5,
              vmax=9.5, interpolation="nearest",
              extent=(res.xs[0] - dx, res.xs[-1] + dx, res.ys[0] - dy, res.ys[-1] + dy))
    b = res.base
    ax.plot(getattr(b, res.x_name), getattr(b, res.y_name), "w+", ms=8, mew=1.5)
    ax.set_xlabel(PARAM_LABELS.get(res.x_name, res.x_name))
    ax.set_ylabel(PARAM_LABELS.get(res.y_name, res.y_name))
    n = code.size
    handles = [Patch(color=cols[c], label=f"{classes[c]} ({np.mean(code == c):.0%})")
               for c in range(10) if np.any(code == c)]
    ax.legend(handles=handles, loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=7,
              frameon=False, title="period in beats", title_fontsize=7)
    ax.set_title((title + "\n" if title else "") +
                 f"default start, t = {res.settings.t_end:g} (transient "
                 f"{res.settings.transient:g}), rtol = {res.settings.rtol:g}; + base point; "
                 f"{n} cells", fontsize=8)
    fig.tight_layout()
    return _finish(fig, path)


def plot_lyapunov_curve(values, lam, lam_err, K, path: str | Path | None = None, *,
                        K_values=None, param: str = "I", title: str = ""):
    """Conditional Lyapunov exponent (with its standard error) and the 0-1 test's K against a
    parameter (``K_values``: where K was computed, default ``values``)."""
    plt = _pyplot()
    fig, ax = plt.subplots(2, 1, figsize=(6.4, 5.0), sharex=True)
    values = np.asarray(values)
    K_values = values if K_values is None else np.asarray(K_values)
    ax[0].errorbar(values, lam, yerr=lam_err, fmt=".", ms=3, lw=0.6, color="C0")
    ax[0].axhline(0, color="0.5", lw=0.8)
    ax[0].set_ylabel(r"conditional $\lambda_{max}$")
    ax[1].plot(K_values, K, ".", ms=3, color="C3")
    ax[1].set_ylim(-0.2, 1.1)
    ax[1].axhline(0.5, color="0.7", lw=0.6, ls="--")
    ax[1].set_ylabel("0-1 test K")
    ax[1].set_xlabel(PARAM_LABELS.get(param, param))
    if title:
        ax[0].set_title(title, fontsize=8)
    fig.tight_layout()
    return _finish(fig, path)


def plot_window_work(hertz, damping, paper_points: Sequence[tuple[float, float, str]] = (),
                     path: str | Path | None = None, *, title: str = ""):
    """Scatter of (damping work, Hertz work) over many windows, the paper's values marked."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 4.2))
    ax.plot(damping, hertz, ".", ms=2, color="C0", alpha=0.6, label="windows of this run")
    lim = max(np.max(hertz, initial=1.0), np.max(damping, initial=1.0)) * 1.05
    ax.plot([0, lim], [0, lim], color="0.6", lw=0.8, label="Hertz = damping")
    for wd, wh, lab in paper_points:
        ax.plot(wd, wh, "*", ms=10, label=lab)
    ax.set_xlabel("damping work (magnitude)")
    ax.set_ylabel("net Hertz work")
    ax.legend(fontsize=7)
    if title:
        ax.set_title(title, fontsize=8)
    fig.tight_layout()
    return _finish(fig, path)


def plot_survival(curves: Sequence[dict[str, Any]], horizon: float, path: str | Path | None = None,
                  *, mark: float | None = None, title: str = ""):
    """Survival curves of transient chaos: the fraction of starts not yet settled against t.

    Each entry of ``curves``: ``label``, ``times`` (settle times, inf = not settled by the
    horizon) and optionally ``fit`` (an :class:`~.transients.EscapeFit`, drawn as its
    exponential from its ``t0``). ``mark`` draws a vertical line (e.g. the paper's t = 5000).
    """
    plt = _pyplot()
    from .transients import survival_curve

    fig, ax = plt.subplots(figsize=(7.6, 3.8))
    t = np.linspace(0.0, horizon, 801)
    never = [c["label"] for c in curves if not np.any(np.isfinite(c["times"]))]
    if never:  # one line for every point none of whose starts ever settled
        ax.plot([0, horizon], [1, 1], color="0.3", lw=2.5, alpha=0.5,
                label="none settled:\n" + "\n".join(", ".join(never[i:i + 3])
                                                      for i in range(0, len(never), 3)))
    shown = [c for c in curves if np.any(np.isfinite(c["times"]))]
    for i, c in enumerate(shown):
        x = np.asarray(c["times"], float)
        s = survival_curve(x, t)
        col = f"C{i % 10}"
        # drawn while some start is unsettled; a dot where the last one settles
        ax.step(t, np.where(s > 0, s, np.nan), where="post", color=col, lw=1.2,
                ls="-" if i < 10 else "--", label=c["label"])
        if not np.any(np.isinf(x)):
            ax.plot([x.max()], [1.0 / x.size], "o", color=col, ms=3)
        fit = c.get("fit")
        if fit is not None and fit.kappa > 0 and fit.n_events >= 3:
            tt = t[t >= fit.t0]
            s0 = survival_curve(x, [fit.t0])[0]
            ax.plot(tt, s0 * np.exp(-fit.kappa * (tt - fit.t0)), ls=":", color=col, lw=1)
    if mark is not None:
        ax.axvline(mark, color="0.5", lw=0.8, ls="--")
    ax.set_yscale("log")
    ax.set_ylim(0.8 / max(len(c["times"]) for c in curves), 1.1)
    ax.set_xlim(0, horizon)
    ax.set_xlabel("t")
    ax.set_ylabel("fraction of starts not yet settled")
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    ax.set_title(title, fontsize=8)
    fig.tight_layout()
    return _finish(fig, path)


def plot_transient_diagram(param: str, values, runs, t_short: float, t_long: float,
                           path: str | Path | None = None, *, points: int = 150, title: str = ""):
    """A bifurcation diagram at the long horizon from :class:`~.transients.LongRun` s (one per
    value), with the values whose regime changed since ``t_short`` marked: chaotic at
    ``t_short`` and settled by ``t_long`` (green, below the axis), or periodic at ``t_short``
    and not at ``t_long`` (red)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    values = np.asarray(values, float)
    for per in (False, True):
        xs, ys = [], []
        for v, r in zip(values, runs):
            if (r.at[t_long].kind == "periodic") != per:
                continue
            h = r.apex_tail_at[t_long][-points:]
            xs.append(np.full(h.size, v))
            ys.append(h)
        if xs:
            ax.scatter(np.concatenate(xs), np.concatenate(ys), s=1.5 if per else 0.6,
                       c=["C0" if per else "k"], alpha=1.0 if per else 0.8, linewidths=0,
                       rasterized=True)
    short = np.array([r.at[t_short].kind for r in runs])
    long_ = np.array([r.at[t_long].kind for r in runs])
    settled = (short == "chaotic") & (long_ != "chaotic")
    lost = (short == "periodic") & (long_ != "periodic")
    top = max([float(np.max(r.apex_tail_at[t_long])) for r in runs if r.apex_tail_at[t_long].size]
              + [1.0])
    if settled.any():
        ax.plot(values[settled], np.full(settled.sum(), -0.04 * top), "^", color="C2", ms=4,
                label=f"chaotic at t = {t_short:g}, settled by {t_long:g} ({settled.sum()})")
    if lost.any():
        ax.plot(values[lost], np.full(lost.sum(), -0.04 * top), "v", color="C3", ms=4,
                label=f"periodic at t = {t_short:g}, not at {t_long:g} ({lost.sum()})")
    if settled.any() or lost.any():
        ax.legend(loc="upper left", fontsize=7)
    ax.set_xlabel(PARAM_LABELS.get(param, param))
    ax.set_ylabel(r"apex height $\bar y$")
    ax.set_xlim(values.min(), values.max())
    ax.set_ylim(bottom=-0.08 * top)
    ax.set_title((title + "\n" if title else "") + f"one start per value; the last {points} apexes "
                 f"before t = {t_long:g} (blue: periodic there, black: not)", fontsize=8)
    fig.tight_layout()
    return _finish(fig, path)
