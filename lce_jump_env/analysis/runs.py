"""Many runs of the batch kernel, each reduced at once to a :class:`RunSummary`.

All runs go through the batch kernel of :func:`lce_jump_env.physics.batch_integrate` (events
only, the rows shared dynamically between the cores) in blocks; each run is reduced at once to a
:class:`RunSummary` (its :class:`~.periods.Regime` and short tails of its Poincare section and
apex heights), so memory stays small however many runs a sweep has. The blocks go to an executor
(:mod:`lce_jump_env.distributed`): here by default, or as Ray tasks on a cluster, with the same
results bit for bit (a row's result depends on the row alone). The sweeps of :mod:`.sweeps` are
built on :func:`run_many` and :func:`_run_units`.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Callable, Sequence

import numba
import numpy as np

from .. import physics as ph
from ..distributed import current_executor
from ..params import as_state
from .periods import MAX_PERIOD, PERIOD_TOL, Regime, classify

__all__ = ["SweepSettings", "RunSummary", "perturbed_starts", "run_many", "SweepEstimate",
           "SweepTooLarge", "estimate_sweep", "MAX_SWEEP_BYTES", "MAX_SWEEP_CPU_SECONDS"]


@dataclass(frozen=True)
class SweepSettings:
    """Integration and classification settings shared by every run of a sweep.

    ``t_end`` and ``transient`` are measured from each run's own start (with continuation, each
    parameter value runs ``t_end`` from the previous value's final state). ``keep`` is the
    length of the section and apex tails kept per run for plotting. With ``stop_converged`` a
    run that has settled on a periodic orbit (its section repeating to ``converge_tol`` over
    ``max(8 k, 32)`` points, checked every ``check_every``) stops early and its record is the
    cycle repeated: the regime, the apex heights and the section points are those of the full
    run to that tolerance, at a fraction of the cost.
    """

    t_end: float = 5000.0
    transient: float = 3000.0
    rtol: float = 1e-10
    atol: float = 1e-10
    h_max: float = 0.5
    tol: float = PERIOD_TOL
    max_period: int = MAX_PERIOD
    keep: int = 200
    max_steps_per_unit: float = 2000.0
    stop_converged: bool = True
    check_every: float = 500.0
    converge_tol: float = 1e-9

    def __post_init__(self):
        from ..simulate import MAX_T_SPAN

        if not (math.isfinite(self.t_end) and 0 < self.t_end <= MAX_T_SPAN):
            raise ValueError(f"t_end must be a positive number <= {MAX_T_SPAN:g} (the longest "
                             f"run), got {self.t_end!r}")
        if not (0 <= self.transient < self.t_end):
            raise ValueError(f"transient must be in [0, t_end), got {self.transient!r}")
        if not (self.rtol > 0 and self.atol > 0):
            raise ValueError("rtol and atol must be positive")
        if self.keep < 1:
            raise ValueError("keep must be >= 1")

    def describe(self) -> str:
        return (f"DOP853 event integrator, rtol = atol = {self.rtol:g}, t = 0..{self.t_end:g}, "
                f"transient {self.transient:g}, period tolerance {self.tol:g}"
                + (f", converged periodic runs stopped at {self.converge_tol:g}"
                   if self.stop_converged else ""))


@dataclass
class RunSummary:
    """One run reduced to its regime, its final state and short tails for plotting."""

    regime: Regime
    final_state: np.ndarray
    section_tail: np.ndarray  # (m, 2): y, ydot at the last m maxima of r
    apex_tail: np.ndarray  # (m,): the last m apex heights
    status: int = 0


# --------------------------------------------------------------------------------------------
# What a sweep will cost, before anything is allocated
# --------------------------------------------------------------------------------------------
#: time units the batch kernel integrates per CPU second at the default tolerance (measured:
#: 8 runs of 2000 time units each at I = 0.47, 0.5 and 0.51, no early stop, on the project's
#: 2-core machine under load: 1.5e5 to 1.65e5)
UNITS_PER_CPU_SECOND = 1.5e5
#: bytes one finished run holds in a sweep (its summary and its share of the sweep's arrays:
#: 2.2 kB at the tracemalloc peak of bifurcation, regime-map and basin sweeps of 200 to 800
#: runs; the tails of ``keep`` points come on top)
RUN_BYTES = 4096
#: events per time unit a row in flight keeps (apexes, maxima of r, light-ons: half of
#: :data:`~lce_jump_env.simulate.EVENT_RATE`) until it is summarised
ROW_EVENT_RATE = 1.0
#: largest sweep :meth:`SweepEstimate.check` lets through: estimated peak memory (bytes) ...
MAX_SWEEP_BYTES = 4e9
#: ... and estimated computing time (CPU seconds: an hour on two cores)
MAX_SWEEP_CPU_SECONDS = 7200.0


class SweepTooLarge(ValueError):
    """A sweep's estimated memory or time is above the limits of :func:`estimate_sweep`."""


@dataclass(frozen=True)
class SweepEstimate:
    """What a sweep of ``runs`` runs, ``block_rows`` of them integrated together, will cost:
    ``bytes`` of peak memory (an upper estimate: 1.2-2x the tracemalloc peak of sweeps of 128
    runs) and ``cpu_seconds`` of computing at :data:`UNITS_PER_CPU_SECOND` (0.7-1x the measured
    CPU time of those sweeps without early stops: short runs pay a fixed cost per call, and
    runs that settle on a periodic orbit stop early, so a sweep of those takes less)."""

    runs: int
    block_rows: int
    t_end: float
    bytes: float
    cpu_seconds: float

    @property
    def over_limit(self) -> bool:
        return self.bytes > MAX_SWEEP_BYTES or self.cpu_seconds > MAX_SWEEP_CPU_SECONDS

    def describe(self, cores: int | None = None) -> str:
        cores = cores or numba.get_num_threads()
        return (f"{self.runs:.3g} run(s) of {self.t_end:g} time units: about "
                f"{_size(self.bytes)} of memory and {_duration(self.cpu_seconds)} of CPU "
                f"time ({_duration(self.cpu_seconds / cores)} on {cores} core(s))")

    def check(self, what: str, flag: str = "--no-limit", length: str = "--t-end") -> None:
        """Raise :class:`SweepTooLarge` naming ``what`` (the requested size), the estimate, the
        limits, ``length`` (the option of a run's length) and ``flag`` (how to go on) if the
        estimate is above a limit."""
        if self.over_limit:
            raise SweepTooLarge(
                f"{what} is {self.describe()}, above the limit of {_size(MAX_SWEEP_BYTES)} and "
                f"{_duration(MAX_SWEEP_CPU_SECONDS)} of CPU time: choose fewer runs or a shorter "
                f"{length}, or pass {flag} to go on")


def _size(b: float) -> str:
    return f"{b / 1e9:.3g} GB" if b >= 1e8 else f"{b / 1e6:.3g} MB"


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.3g} s"
    if s < 7200:
        return f"{s / 60:.3g} min"
    if s < 86400 * 3:
        return f"{s / 3600:.3g} h"
    return f"{s / 86400:.3g} days"


def estimate_sweep(runs: float, block_rows: float, settings: SweepSettings, *,
                   held: float | None = None, run_extra: float = 0.0) -> SweepEstimate:
    """Peak memory and CPU time of ``runs`` runs of ``settings``, integrated ``block_rows`` at a
    time (the rows of one kernel call: their events are held until they are summarised).

    ``held`` is how many time units of events a row in flight holds (default its whole run,
    ``settings.t_end``; the long runs of :mod:`.transients` keep a window), ``run_extra`` the
    bytes a finished run holds beyond a summary. Pure arithmetic on the sizes, so a request of
    any size is estimated at once: the sweep commands call it before they allocate anything
    (:meth:`SweepEstimate.check`).
    """
    st = settings
    runs = float(runs)
    rows = float(min(max(block_rows, 1), max(runs, 1)))
    held = st.t_end if held is None else min(float(held), st.t_end)
    seg = min(st.check_every, st.t_end) if st.stop_converged else st.t_end
    keep = min(st.keep, ROW_EVENT_RATE * st.t_end + 64)
    per_run = RUN_BYTES + 3 * 8 * keep + float(run_extra)
    per_row = ph.N_EV_COLS * 8 * ((1.5 * seg + 64) + ROW_EVENT_RATE * held)
    # the step count grows like tol^(-1/8) (DOP853's order); measured at the default 1e-10
    cost = max(1.0, (1e-10 / min(st.rtol, st.atol)) ** 0.125)
    return SweepEstimate(int(runs), int(rows), st.t_end, runs * per_run + rows * per_row,
                         runs * st.t_end * cost / UNITS_PER_CPU_SECOND)


def perturbed_starts(n: int, state0=None, eps: float = 1e-9, seed: int = 0) -> np.ndarray:
    """``n`` starts near ``state0``: row 0 is ``state0`` itself, rows ``1..n-1`` add
    ``eps * N(0, 1)`` to the height ``y`` (seeded)."""
    s = as_state(state0)
    S = np.repeat(s[None], n, axis=0)
    if n > 1:
        S[1:, 0] += eps * np.random.default_rng(seed).standard_normal(n - 1)
    return S


# --------------------------------------------------------------------------------------------
# The block runner
# --------------------------------------------------------------------------------------------
_MASK = (1 << ph.APEX) | (1 << ph.R_MAX) | (1 << ph.LIGHT_ON)


def _summarise(ev: np.ndarray, status: int, final: np.ndarray, st: SweepSettings) -> RunSummary:
    kind = ev[:, 0]
    sec = ev[kind == ph.R_MAX, 1:]
    ap = ev[kind == ph.APEX, 1:3]
    n_sw = int(np.sum(kind == ph.LIGHT_ON))
    reg = classify(sec, ap, n_sw, tol=st.tol, max_period=st.max_period, status=status,
                   keep=st.keep)
    return RunSummary(reg, final.copy(), sec[-st.keep:, 1:3].copy(), ap[-st.keep:, 1].copy(),
                      int(status))


def _integrate_rows(P: np.ndarray, S0: np.ndarray, st: SweepSettings) -> list[RunSummary]:
    """Run every row from ``t = 0`` to ``st.t_end`` in one parallel batch and summarise it.

    With ``st.stop_converged`` the rows are advanced in segments of ``st.check_every``; a row
    whose Poincare section already repeats with some period to ``st.converge_tol`` has settled
    on a stable periodic orbit and stops there: the rest of its record is that cycle repeated
    (to the tolerance, what integrating on would give), and its final state is the state on
    the orbit where it stopped.
    """
    n = P.shape[0]
    S = np.ascontiguousarray(S0, dtype=np.float64).copy()
    P = np.ascontiguousarray(P, dtype=np.float64)
    M = ph.initial_modes(S, P)
    T = np.zeros(n)
    H = np.full(n, 1e-3)
    stop = st.stop_converged and st.check_every < st.t_end
    seg = st.check_every if stop else st.t_end
    # the convergence checks need the section before the transient too
    REC = np.full(n, 0.0 if stop else float(st.transient))
    m = int(1.5 * min(seg, st.t_end - (0.0 if stop else st.transient))) + 64
    EV = np.empty((n, m, ph.N_EV_COLS))
    N_EV = np.zeros(n, dtype=np.int64)
    STATUS = np.zeros(n, dtype=np.int64)
    chunks: list[list[np.ndarray]] = [[] for _ in range(n)]
    max_steps = int(st.max_steps_per_unit * st.t_end) + 100000
    running = np.ones(n, dtype=bool)
    final_status = np.zeros(n, dtype=np.int64)
    cycles: dict[int, tuple[np.ndarray, float, float]] = {}
    t_seg = 0.0
    while running.any():
        t_seg = min(t_seg + seg, st.t_end)
        busy = running.copy()
        while busy.any():
            # only the rows still integrating go to the kernel, in a scattered order (the
            # slices of _advance then mix rows of every cost)
            idx = _spread(np.flatnonzero(busy))
            s, mo, t, h = S[idx], M[idx], T[idx], H[idx]
            _advance(s, mo, t, np.full(idx.size, t_seg), h, P[idx], st, EV[:idx.size],
                     N_EV[:idx.size], STATUS[:idx.size], REC[idx], max_steps)
            S[idx], M[idx], T[idx], H[idx] = s, mo, t, h
            status = STATUS[:idx.size]
            for j, k in enumerate(idx):
                if N_EV[j]:
                    chunks[k].append(EV[j, :N_EV[j]].copy())
            failed = (status != ph.DONE) & (status != ph.EV_FULL)
            final_status[idx[failed]] = status[failed]
            running[idx[failed]] = False
            busy[idx[status != ph.EV_FULL]] = False
        if t_seg >= st.t_end:
            break
        # the test needs at most 8 * 32 + 32 section points: the last few segments suffice
        n_recent = int(math.ceil(1300.0 / seg)) + 1
        for k in np.flatnonzero(running):
            recent = chunks[k][-n_recent:]
            if not recent:
                continue
            cyc = _converged_cycle(np.concatenate(recent), st)
            if cyc is not None:
                cycles[k] = cyc
                running[k] = False
    out = []
    for k in range(n):
        ev = np.concatenate(chunks[k]) if chunks[k] else np.empty((0, ph.N_EV_COLS))
        if k in cycles:
            ev = _repeat_cycle(ev, *cycles[k], st)
        else:
            ev = ev[ev[:, 1] >= st.transient]
        out.append(_summarise(ev, int(final_status[k]), S[k], st))
    return out


def _advance(S, M, T, T_END, H, P, st: SweepSettings, EV, N_EV, STATUS, REC,
             max_steps: int) -> None:
    """:func:`~.physics.batch_integrate` on these rows, scheduled dynamically: the rows go in
    small slices through a queue that numba's thread count of Python threads drain, each
    running :func:`~.physics.batch_integrate_nogil` (the same per-row kernel, the GIL
    released) on the next slice; a thread done with cheap rows takes more, where ``prange``
    would give each core a fixed half. The results do not depend on the slicing (each row is
    integrated alone)."""
    n = S.shape[0]
    threads = min(numba.get_num_threads(), n)
    args = (st.rtol, st.atol, st.h_max)

    def run(a: int, b: int) -> None:
        ph.batch_integrate_nogil(S[a:b], M[a:b], T[a:b], T_END[a:b], H[a:b], P[a:b], *args,
                                 EV[a:b], N_EV[a:b], STATUS[a:b], REC[a:b], _MASK, max_steps,
                                 -1)

    if threads <= 1:
        run(0, n)
        return
    size = max(1, n // (4 * threads))
    pool = ThreadPoolExecutor(threads, thread_name_prefix="lce_jump_rows")
    try:
        for f in [pool.submit(run, a, min(a + size, n)) for a in range(0, n, size)]:
            f.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _spread(idx: np.ndarray) -> np.ndarray:
    """A fixed pseudo-random order of ``idx`` (deterministic: results never depend on it)."""
    return idx[np.random.default_rng(idx.size).permutation(idx.size)]


def _converged_cycle(ev: np.ndarray, st: SweepSettings):
    """``(cycle events, t_a, t_b)`` if the section of ``ev`` repeats to ``st.converge_tol``
    over the last ``max(8 k, 32)`` points with some period ``k``, else None."""
    kind = ev[:, 0]
    sec = ev[kind == ph.R_MAX]
    n = sec.shape[0]
    if n < 40:
        return None
    # one vectorised pre-test of every lag on the last 32 points; most rows (chaotic or still
    # converging) fail it, and only the surviving lags get the full test below
    lags = np.arange(1, min(st.max_period, n - 32) + 1)
    last = sec[-32:, 2:4]
    idx = np.arange(n - 32, n)[None, :] - lags[:, None]
    close = np.all(np.abs(sec[idx, 2:4] - last[None]) <= st.converge_tol * (1.0 + np.abs(last)),
                   axis=(1, 2))
    if not close.any():
        return None
    k = None
    for kk in lags[close]:
        need = max(8 * kk, 32)
        if sec.shape[0] < need + kk:
            break
        a = sec[-need:, 2:4]
        b = sec[-need - kk:-kk, 2:4]
        if np.all(np.abs(a - b) <= st.converge_tol * (1.0 + np.abs(a))):
            k = int(kk)
            break
    if k is None:
        return None
    t_a, t_b = sec[-1 - k, 1], sec[-1, 1]
    cyc = ev[(ev[:, 1] > t_a) & (ev[:, 1] <= t_b)]
    if not np.any(cyc[:, 0] == ph.LIGHT_ON):
        return None  # the beating has died: not a cycle of the jumping
    return cyc, float(t_a), float(t_b)


def _repeat_cycle(ev: np.ndarray, cyc: np.ndarray, t_a: float, t_b: float,
                  st: SweepSettings) -> np.ndarray:
    """The record after the transient of a row stopped on a periodic orbit at ``t_b``: its own
    events up to ``t_b``, then the cycle ``(t_a, t_b]`` repeated up to ``t_end``."""
    period = t_b - t_a
    real = ev[(ev[:, 1] >= st.transient) & (ev[:, 1] <= t_b)]
    n_rep = int(math.ceil((st.t_end - t_b) / period)) + 1
    shifts = period * np.arange(1, n_rep + 1)
    rep = np.repeat(cyc[None], n_rep, axis=0)
    rep[:, :, 1] += shifts[:, None]
    rep = rep.reshape(-1, cyc.shape[1])
    rep = rep[(rep[:, 1] <= st.t_end) & (rep[:, 1] >= st.transient)]
    return np.concatenate([real, rep])


def run_many(P: np.ndarray, S0: np.ndarray, settings: SweepSettings | None = None, *,
             block: int = 64, progress: Callable[[int], None] | None = None,
             executor=None) -> list[RunSummary]:
    """Run rows ``(P[k], S0[k])`` in parallel blocks of ``block`` rows; ``progress(n)`` is called
    after each block with the number of rows it finished.

    The blocks go to ``executor`` (default :func:`~.distributed.current_executor`: here, or
    the Ray cluster of an enclosing :func:`~.distributed.ray_session`, which cuts them smaller);
    each row's result is the same wherever and with whichever rows it runs."""
    st = settings or SweepSettings()
    P = np.atleast_2d(np.asarray(P, dtype=float))
    S0 = np.atleast_2d(np.asarray(S0, dtype=float))
    if P.shape[0] != S0.shape[0]:
        raise ValueError(f"P has {P.shape[0]} rows but S0 has {S0.shape[0]}")
    ex = executor or current_executor()
    n = P.shape[0]
    size = ex.chunk_rows(n, block)
    starts = list(range(0, n, size))
    out: list[list[RunSummary] | None] = [None] * len(starts)
    for k, res in ex.imap(_integrate_rows, ((P[a:a + size], S0[a:a + size]) for a in starts),
                          st):
        out[k] = res
        if progress is not None:
            progress(len(res))
    return [r for chunk in out for r in chunk]


def _run_units(units: Sequence[tuple[np.ndarray, np.ndarray]], st: SweepSettings, block: int,
               on_unit: Callable[[int, list[RunSummary]], None], bar, executor=None) -> None:
    """Run the rows of every unit (a parameter value with its starts, a grid row: rows ``P``,
    starts ``S``) in chunks of at most ``block`` rows through the executor; ``on_unit(u,
    runs)`` as soon as unit ``u`` is complete (the sweep caches it there), the progress bar
    advanced by every finished chunk."""
    ex = executor or current_executor()
    rows = [(u, j) for u, (P, _) in enumerate(units) for j in range(P.shape[0])]
    if not rows:
        return
    size = ex.chunk_rows(len(rows), block)
    chunks = [rows[a:a + size] for a in range(0, len(rows), size)]
    args = ((np.array([units[u][0][j] for u, j in c]), np.array([units[u][1][j] for u, j in c]))
            for c in chunks)
    pending: dict[int, list[RunSummary | None]] = {}
    for k, res in ex.imap(_integrate_rows, args, st):
        for (u, j), r in zip(chunks[k], res):
            got = pending.setdefault(u, [None] * units[u][0].shape[0])
            got[j] = r
            if all(x is not None for x in got):
                on_unit(u, pending.pop(u))
        if bar is not None:
            bar.update(len(chunks[k]))


def _progress_bar(total: int, desc: str, enabled: bool, unit: str = "run"):
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=total, desc=desc, unit=unit, leave=False, dynamic_ncols=True)
