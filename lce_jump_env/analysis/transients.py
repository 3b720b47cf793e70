"""Transient chaos: long runs until every start has settled, settle times and survival curves.

A run is integrated with exact resumes (:func:`lce_jump_env.physics.batch_integrate_resumable`)
in segments of ``seg`` time units until it has *settled* (its Poincare section repeats with some
period to ``converge_tol`` over ``max(8 k, 32)`` points, or the beating has died) or has reached
the ``horizon``. Because the integrator carries its step memory, where the run is cut into
segments changes nothing: the run is the uninterrupted run, and its classification at any
segment end ``T`` (on the section over ``[T - window, T]``, as the t = 5000 reproduction does
over 3000-5000) is read from the same run.

Its *settle time* is the time it first locks onto its final orbit: the first maximum of r from
which the section repeats with the orbit's period to ``tol`` (the classifier's tolerance) through
the end of the run; for a run whose beating died, its last light switch. A run that has not
settled by the horizon has an infinite settle time (censored).

The *survival curve* of the chaos is the fraction of starts not yet settled against t. For
transient chaos it decays as ``exp(-kappa t)``: :func:`escape_rate` estimates ``kappa`` and the
mean lifetime ``1/kappa`` with an interval from censored lifetimes.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from .. import physics as ph
from .periods import MAX_PERIOD, PERIOD_TOL, REGIME_KINDS, Regime, classify
from ..params import as_params

__all__ = [
    "LongSettings",
    "LongRun",
    "long_runs",
    "settle_time",
    "EscapeFit",
    "escape_rate",
    "survival_curve",
    "PointTransients",
    "point_transients",
    "as_bifurcation",
]

_MASK = (1 << ph.APEX) | (1 << ph.R_MAX) | (1 << ph.LIGHT_ON)


@dataclass(frozen=True)
class LongSettings:
    """Settings of long-horizon runs.

    ``checkpoints`` are the horizons at which the full regime of each run is kept (the regime
    kind is kept at every segment end); the final ``horizon`` is always one. ``memory`` is the
    length of the event record kept per run (it must hold the window and the lock onto an
    orbit, which the convergence test sees within ``max(8 k, 32) + k`` beats).
    """

    horizon: float = 50000.0
    seg: float = 500.0
    window: float = 2000.0
    checkpoints: tuple[float, ...] = (5000.0,)
    rtol: float = 1e-10
    atol: float = 1e-10
    h_max: float = 0.5
    tol: float = PERIOD_TOL
    max_period: int = MAX_PERIOD
    converge_tol: float = 1e-9
    memory: float = 4000.0
    keep: int = 200
    max_steps_per_unit: float = 2000.0

    def __post_init__(self):
        if not (math.isfinite(self.horizon) and self.horizon > 0):
            raise ValueError(f"horizon must be a positive number, got {self.horizon!r}")
        if not (0 < self.seg <= self.horizon):
            raise ValueError(f"seg must be in (0, horizon], got {self.seg!r}")
        if not (0 < self.window <= self.memory):
            raise ValueError("need 0 < window <= memory")
        for c in self.checkpoints:
            if not (self.window <= c <= self.horizon) or abs(c / self.seg - round(c / self.seg)) > 1e-9:
                raise ValueError(f"checkpoint {c:g} must be a multiple of seg = {self.seg:g} "
                                 f"in [window, horizon] = [{self.window:g}, {self.horizon:g}]")

    @property
    def horizons(self) -> np.ndarray:
        """The segment ends ``seg, 2 seg, ..., horizon``."""
        n = int(math.ceil(self.horizon / self.seg - 1e-9))
        return np.minimum(self.seg * np.arange(1, n + 1), self.horizon)

    def describe(self) -> str:
        return (f"DOP853 event integrator with exact resumes, rtol = atol = {self.rtol:g}, "
                f"t = 0..{self.horizon:g} or until settled (section repeating to "
                f"{self.converge_tol:g}), regimes on {self.window:g}-unit windows, "
                f"period tolerance {self.tol:g}")


@dataclass
class LongRun:
    """One start run until it settled or reached the horizon."""

    settle_time: float  # first lock onto its final orbit; inf if not settled by the horizon
    t_stop: float  # where the run stopped (settled, failed or horizon)
    final: Regime  # the regime at the horizon (of the settled orbit, once settled)
    kinds: np.ndarray  # regime kind index (REGIME_KINDS) at every segment end
    at: dict[float, Regime] = field(default_factory=dict)  # full regimes at the checkpoints
    settle_bound: bool = False  # the lock began before the kept record: settle_time is an upper bound
    status: int = 0
    apex_tail: np.ndarray = field(default_factory=lambda: np.empty(0))  # last apexes at the horizon
    apex_tail_at: dict[float, np.ndarray] = field(default_factory=dict)
    final_state: np.ndarray = field(default_factory=lambda: np.full(5, np.nan))

    @property
    def settled(self) -> bool:
        return math.isfinite(self.settle_time)

    def kind_at(self, t: float, settings: LongSettings) -> str:
        """The regime kind of the window ending at segment end ``t``."""
        i = int(round(t / settings.seg)) - 1
        if not 0 <= i < self.kinds.size:
            raise ValueError(f"no segment ends at t = {t:g}")
        return REGIME_KINDS[int(self.kinds[i])]

    def to_dict(self) -> dict[str, Any]:
        return dict(settle_time=self.settle_time if self.settled else None,
                    settle_bound=self.settle_bound, t_stop=self.t_stop, status=self.status,
                    final=self.final.to_dict(),
                    at={f"{t:g}": r.to_dict() for t, r in self.at.items()},
                    kinds=[REGIME_KINDS[int(k)] for k in self.kinds])


# --------------------------------------------------------------------------------------------
# Settling: convergence test and the settle time
# --------------------------------------------------------------------------------------------
def _converged_period(sec: np.ndarray, tol: float, max_period: int) -> int | None:
    """Smallest ``k`` with the last ``max(8 k, 32)`` section points ``(y, ydot)`` each within
    ``tol (1 + |x|)`` of the point ``k`` earlier, or None."""
    n = sec.shape[0]
    if n < 40:
        return None
    yv = sec[:, 1:3]
    last = yv[-32:]
    lags = np.arange(1, min(max_period, n - 32) + 1)
    idx = np.arange(n - 32, n)[None, :] - lags[:, None]
    close = np.all(np.abs(yv[idx] - last[None]) <= tol * (1.0 + np.abs(last)), axis=(1, 2))
    for k in lags[close]:
        need = max(8 * int(k), 32)
        if n < need + k:
            return None
        a = yv[-need:]
        b = yv[-need - k:-k]
        if np.all(np.abs(a - b) <= tol * (1.0 + np.abs(a))):
            return int(k)
    return None


def settle_time(sec: np.ndarray, k: int, tol: float = PERIOD_TOL) -> tuple[float, bool]:
    """Time of the first section point from which the section repeats with period ``k``.

    ``sec`` is ``(n, >=3)`` rows ``(t, y, ydot, ...)`` ending on the orbit. Returns
    ``(t_settle, bound)``: the time of the first point of the first cycle that every later
    cycle repeats within ``tol`` (absolute and relative, as the classifier), and whether the
    whole record already repeats (the lock began before it: ``t_settle`` is then an upper
    bound).
    """
    sec = np.asarray(sec, float)
    yv = sec[:, 1:3]
    a = yv[k:]
    b = yv[:-k]
    ok = np.all(np.abs(a - b) <= tol + tol * np.abs(a), axis=1)
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        return float(sec[0, 0]), True
    j = int(bad[-1]) + 1  # ok[j:] all true: points j + k, j + k + 1, ... repeat k back
    return float(sec[j, 0]), False


# --------------------------------------------------------------------------------------------
# The runner
# --------------------------------------------------------------------------------------------
def _regime(ev: np.ndarray, t_a: float, t_b: float, st: LongSettings, status: int) -> Regime:
    sel = ev[(ev[:, 1] >= t_a) & (ev[:, 1] <= t_b)]
    kind = sel[:, 0]
    return classify(sel[kind == ph.R_MAX, 1:], sel[kind == ph.APEX, 1:3],
                    int(np.sum(kind == ph.LIGHT_ON)), tol=st.tol, max_period=st.max_period,
                    status=status, keep=st.keep)


def long_runs(P: np.ndarray, S0: np.ndarray, settings: LongSettings | None = None, *,
              progress: Callable[[int], None] | None = None) -> list[LongRun]:
    """Run rows ``(P[k], S0[k])`` in one parallel batch until each has settled or reached the
    horizon; ``progress(n)`` is called with the number of rows that finished in a segment."""
    st = settings or LongSettings()
    P = np.ascontiguousarray(np.atleast_2d(P), dtype=np.float64)
    S = np.ascontiguousarray(np.atleast_2d(S0), dtype=np.float64).copy()
    n = P.shape[0]
    if S.shape[0] != n:
        raise ValueError(f"P has {n} rows but S0 has {S.shape[0]}")
    M = ph.initial_modes(S, P)
    MEM = ph.fresh_memory(n)
    T = np.zeros(n)
    H = np.full(n, 1e-3)
    m = int(1.5 * st.seg) + 64
    EV = np.empty((n, m, ph.N_EV_COLS))
    N_EV = np.zeros(n, dtype=np.int64)
    STATUS = np.zeros(n, dtype=np.int64)
    max_steps = int(st.max_steps_per_unit * st.horizon) + 100000
    ends = st.horizons
    n_seg = ends.size
    records: list[np.ndarray] = [np.empty((0, ph.N_EV_COLS)) for _ in range(n)]
    kinds = np.full((n, n_seg), -1, dtype=np.int64)
    at: list[dict[float, Regime]] = [{} for _ in range(n)]
    tails: list[dict[float, np.ndarray]] = [{} for _ in range(n)]
    final: list[Regime | None] = [None] * n
    settle = np.full(n, np.inf)
    bound = np.zeros(n, dtype=bool)
    t_stop = np.full(n, np.nan)
    status_out = np.zeros(n, dtype=np.int64)
    running = np.ones(n, dtype=bool)
    checkpoints = set(float(c) for c in st.checkpoints) | {float(ends[-1])}
    rng = np.random.default_rng(n)
    for i_seg, t_seg in enumerate(ends):
        busy = running.copy()
        new: list[list[np.ndarray]] = [[] for _ in range(n)]
        while busy.any():
            idx = np.flatnonzero(busy)
            idx = idx[rng.permutation(idx.size)]  # spread costly neighbours over the cores
            s, mo, me, t, h = S[idx], M[idx], MEM[idx], T[idx], H[idx]
            ph.batch_integrate_resumable(s, mo, me, t, np.full(idx.size, t_seg), h, P[idx],
                                         st.rtol, st.atol, st.h_max, EV[:idx.size],
                                         N_EV[:idx.size], STATUS[:idx.size], np.zeros(idx.size),
                                         _MASK, max_steps)
            S[idx], M[idx], MEM[idx], T[idx], H[idx] = s, mo, me, t, h
            stat = STATUS[:idx.size]
            for j, k in enumerate(idx):
                if N_EV[j]:
                    new[k].append(EV[j, :N_EV[j]].copy())
            failed = (stat != ph.DONE) & (stat != ph.EV_FULL)
            status_out[idx[failed]] = stat[failed]
            busy[idx[stat != ph.EV_FULL]] = False
        n_done = 0
        for k in np.flatnonzero(running):
            if new[k]:
                records[k] = np.concatenate([records[k]] + new[k])
            ev = records[k]
            ev = ev[ev[:, 1] >= t_seg - st.memory]
            records[k] = ev
            failed = status_out[k] != 0
            reg = _regime(ev, t_seg - st.window, t_seg, st, int(status_out[k]))
            kinds[k, i_seg] = REGIME_KINDS.index(reg.kind)
            if t_seg in checkpoints:
                at[k][t_seg] = reg
                tails[k][t_seg] = _apex_tail(ev, t_seg, st.keep)
            done = failed
            if not failed:
                sec = ev[ev[:, 0] == ph.R_MAX]
                if reg.kind == "rest":
                    on = ev[ev[:, 0] == ph.LIGHT_ON, 1]
                    settle[k] = float(on[-1]) if on.size else 0.0
                    done = True
                elif reg.kind in ("periodic", "no_jump"):
                    kk = _converged_period(sec[:, 1:4], st.converge_tol, st.max_period)
                    if kk is not None and np.any(ev[ev[:, 1] > sec[-1 - kk, 1], 0] == ph.LIGHT_ON):
                        settle[k], bound[k] = settle_time(sec[:, 1:], reg.period, st.tol)
                        done = True
            if done or i_seg == n_seg - 1:
                running[k] = False
                final[k] = reg
                t_stop[k] = float(T[k]) if failed else float(t_seg)
                n_done += 1
                # the settled regime holds at every later segment end and checkpoint
                kinds[k, i_seg + 1:] = kinds[k, i_seg]
                for c in checkpoints:
                    if c > t_seg:
                        at[k][c] = reg
                        tails[k][c] = _apex_tail(ev, t_seg, st.keep)
        if progress is not None and n_done:
            progress(n_done)
        if not running.any():
            break
    out = []
    for k in range(n):
        out.append(LongRun(float(settle[k]), float(t_stop[k]), final[k], kinds[k], at[k],
                           bool(bound[k]), int(status_out[k]), tails[k][float(ends[-1])],
                           tails[k], S[k].copy()))
    return out


def _apex_tail(ev: np.ndarray, t: float, keep: int) -> np.ndarray:
    ap = ev[(ev[:, 0] == ph.APEX) & (ev[:, 1] <= t), 2]
    return ap[-keep:].copy()


# --------------------------------------------------------------------------------------------
# Survival of the chaos and its escape rate
# --------------------------------------------------------------------------------------------
def survival_curve(times: Sequence[float], t: Sequence[float]) -> np.ndarray:
    """Fraction of ``times`` (settle times; inf = not settled) above each ``t``."""
    x = np.asarray(times, float)
    tt = np.asarray(t, float)
    if x.size == 0:
        return np.full(tt.shape, np.nan)
    return np.mean(x[None, :] > tt[:, None], axis=1)


@dataclass(frozen=True)
class EscapeFit:
    """Escape rate ``kappa`` of an exponential tail ``P(tau > t | tau > t0) = exp(-kappa (t -
    t0))`` fitted to lifetimes censored at ``horizon``, with a ``level`` interval."""

    kappa: float
    lo: float
    hi: float
    n: int  # lifetimes alive at t0
    n_events: int  # of them, ended before the horizon
    exposure: float  # total time at risk after t0
    t0: float
    horizon: float
    level: float
    ks: float = float("nan")  # Kolmogorov-Smirnov distance of the tail to the fit
    ks_p: float = float("nan")  # its parametric-bootstrap p value

    @property
    def lifetime(self) -> float:
        return 1.0 / self.kappa if self.kappa > 0 else math.inf

    @property
    def lifetime_interval(self) -> tuple[float, float]:
        return (1.0 / self.hi if self.hi > 0 else math.inf,
                1.0 / self.lo if self.lo > 0 else math.inf)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        lo, hi = self.lifetime_interval
        d.update(lifetime=self.lifetime, lifetime_lo=lo, lifetime_hi=hi)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in d.items()}


def _conv(count: float, E: float, dt: float) -> float:
    """A count of ends over exposure ``E`` as a rate (the geometric form for lattice times)."""
    if E <= 0:
        return math.nan
    return count / E if dt <= 0 else math.log1p(count * dt / E) / dt


def _exposure(x: np.ndarray, h: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Times at risk and censoring flags of lifetimes ``x`` (measured from the tail's start)
    observed up to ``h``. On a lattice of step ``dt`` a lifetime above ``h`` was at risk at
    least ``h + dt``."""
    cens = ~(x <= h)
    return np.where(cens, h + (dt if dt > 0 else 0.0), x), cens


def escape_rate(times: Sequence[float], horizon: float, *, t0: float = 0.0, level: float = 0.95,
                dt: float = 0.0, n_boot: int = 500, seed: int = 0) -> EscapeFit:
    """Maximum-likelihood escape rate of lifetimes ``times`` (inf or > ``horizon``: censored).

    Only lifetimes from ``t0`` on count (the tail after ``t0``; by the memorylessness of an
    exponential its rate does not depend on ``t0``). ``kappa = d / E`` with ``d`` ends before
    the horizon and ``E`` the time at risk after ``t0``; the interval is the chi-square one of
    a Poisson count, ``[chi2(a/2; 2d), chi2(1 - a/2; 2d + 2)] / 2E``. For lifetimes counted in
    whole steps of ``dt`` (a map: lifetime ``n dt`` with ``P(n >= m) = q^m``), the geometric
    law's ``kappa = ln(1 + d dt / E) / dt = -ln(q) / dt``. The Kolmogorov-Smirnov distance of
    the tail to the fit and a parametric-bootstrap p value tell whether the tail is
    exponential (``n_boot = 0`` or fewer than 3 ends: not computed).
    """
    from scipy.stats import chi2

    x = np.asarray(times, float)
    x = (x[x >= t0] if dt > 0 else x[x > t0]) - t0
    h = float(horizon) - t0
    n = int(x.size)
    life, cens = _exposure(x, h, dt)
    d = int(np.sum(~cens))
    E = float(np.sum(life))
    a = 1.0 - level
    kappa = _conv(d, E, dt)
    lo = 0.0 if d == 0 else _conv(chi2.ppf(a / 2, 2 * d) / 2, E, dt)
    hi = _conv(chi2.ppf(1 - a / 2, 2 * d + 2) / 2, E, dt)
    ks = ks_p = float("nan")
    if d >= 3 and n_boot > 0:
        ks = _ks(x, cens, kappa, dt)
        rng = np.random.default_rng(seed)
        hits = 0
        for _ in range(n_boot):
            sim = _draw(rng, n, kappa, dt)
            ls, cs = _exposure(sim, h, dt)
            ds = int(np.sum(~cs))
            k_sim = _conv(ds, float(np.sum(ls)), dt)
            hits += (_ks(sim, cs, k_sim, dt) if ds else 1.0) >= ks
        ks_p = (hits + 1) / (n_boot + 1)
    return EscapeFit(float(kappa), float(lo), float(hi), n, d, E, float(t0), float(horizon),
                     float(level), float(ks), float(ks_p))


def _draw(rng, n: int, kappa: float, dt: float) -> np.ndarray:
    if dt <= 0:
        return rng.exponential(1.0 / kappa, n)
    q = math.exp(-kappa * dt)  # survival per step
    return dt * (rng.geometric(1.0 - q, n) - 1)


def _ks(x: np.ndarray, cens: np.ndarray, kappa: float, dt: float) -> float:
    """Largest distance between the empirical survival of lifetimes ``x`` (censored only at
    the horizon) and the fitted ``exp(-kappa t)``, on both sides of each observed end."""
    ends = np.unique(x[~cens])
    if ends.size == 0:
        return 0.0
    xs = np.sort(x)
    after = 1.0 - np.searchsorted(xs, ends, side="right") / x.size  # P(T > end), empirical
    before = 1.0 - np.searchsorted(xs, ends, side="left") / x.size  # P(T >= end)
    lag = dt if dt > 0 else 0.0  # on a lattice P(T > n dt) = q^(n + 1)
    return float(max(np.max(np.abs(after - np.exp(-kappa * (ends + lag)))),
                     np.max(np.abs(before - np.exp(-kappa * ends)))))


# --------------------------------------------------------------------------------------------
# Ensembles at parameter points and along a parameter
# --------------------------------------------------------------------------------------------
@dataclass
class PointTransients:
    """The long runs of ``starts`` nearby starts at one parameter point."""

    param: str
    value: float
    runs: list[LongRun]
    settings: LongSettings

    @property
    def settle_times(self) -> np.ndarray:
        return np.array([r.settle_time for r in self.runs])

    def kind_fractions(self, t: float) -> dict[str, float]:
        """Fractions of the starts in each regime kind on the window ending at ``t``."""
        ks = [r.kind_at(t, self.settings) for r in self.runs]
        return {k: ks.count(k) / len(ks) for k in REGIME_KINDS if k in ks}

    def regimes(self, t: float) -> list[Regime]:
        """The full regimes at checkpoint ``t``."""
        return [r.at[float(t)] for r in self.runs]

    def unsettled(self, t: float) -> float:
        """Fraction of the starts not settled by ``t``."""
        return float(survival_curve(self.settle_times, [t])[0])

    def fit(self, t0: float, **kw) -> EscapeFit:
        """Escape rate of the starts still unsettled at ``t0``."""
        return escape_rate(self.settle_times, self.settings.horizon, t0=t0, **kw)


def point_transients(points: Sequence[tuple[str, float]], *, base=None, starts: int = 32,
                     eps: float = 1e-9, seed: int = 0, state0=None,
                     settings: LongSettings | None = None, block_rows: int = 128,
                     progress: bool = False) -> list[PointTransients]:
    """Long runs of the default start and ``starts - 1`` perturbations of it
    (:func:`~.sweeps.perturbed_starts`, the t = 5000 ensembles' starts) at every point
    ``(param, value)``, in parallel blocks of about ``block_rows`` rows."""
    from .runs import _progress_bar, perturbed_starts

    st = settings or LongSettings()
    b = as_params(base)
    S0 = perturbed_starts(starts, state0, eps, seed)
    rows = [(i, j) for i in range(len(points)) for j in range(starts)]
    P_all = [b.replace(**{param: float(v)}).as_array() for param, v in points]
    got: dict[tuple[int, int], LongRun] = {}
    bar = _progress_bar(len(rows), "long runs", progress)
    per_block = max(1, block_rows // starts) * starts
    try:
        for a in range(0, len(rows), per_block):
            blk = rows[a:a + per_block]
            P = np.array([P_all[i] for i, _ in blk])
            S = np.array([S0[j] for _, j in blk])
            res = long_runs(P, S, st, progress=None if bar is None else bar.update)
            got.update(zip(blk, res))
    finally:
        if bar is not None:
            bar.close()
    return [PointTransients(param, float(v), [got[(i, j)] for j in range(starts)], st)
            for i, (param, v) in enumerate(points)]


def as_bifurcation(param: str, values: Sequence[float], runs: Sequence[LongRun], t: float,
                   base=None):
    """The regimes of one long run per value at checkpoint ``t`` as a
    :class:`~.sweeps.BifurcationResult` (for its interval summaries and plots)."""
    from .runs import RunSummary, SweepSettings
    from .sweeps import BifurcationResult

    rows = [[RunSummary(r.at[float(t)], r.final_state, np.empty((0, 2)),
                        r.apex_tail_at[float(t)])] for r in runs]
    sw = SweepSettings(t_end=float(t), transient=float(t) - 2000.0 if t > 2000 else 0.0,
                       stop_converged=False)
    return BifurcationResult(param, np.asarray(values, float), rows, as_params(base), sw, 1, 0.0,
                             False)
