"""Drivers for many runs: bifurcation diagrams, ensembles of nearby starts, basin and regime maps.

All runs go through the batch kernel of :func:`lce_jump_env.physics.batch_integrate` (events
only, the rows shared dynamically between the cores) in blocks; each run is reduced at once to a
:class:`RunSummary` (its :class:`~.analysis.Regime` and short tails of its Poincare section and
apex heights), so memory stays small however many runs a sweep has. The blocks go to an executor
(:mod:`lce_jump_env.distributed`): here by default, or as Ray tasks on a cluster, with the same
results bit for bit (a row's result depends on the row alone).

Long sweeps are resumable: with a ``cache_dir`` every finished parameter value (or grid row) is
written to its own ``.npz`` file under a key made of every setting that affects the result, and
``resume=True`` loads what is there instead of recomputing it. Each file also holds that key, and
is checked on loading (the key, every array's dtype and shape, the number of runs); a file that
fails a check (cut short, empty, garbled, from other settings) is recomputed with a warning. A ``KeyboardInterrupt`` stops a
sweep after the current block; the result holds what was finished (``interrupted=True``).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numba
import numpy as np

from . import physics as ph
from .analysis import MAX_PERIOD, PERIOD_TOL, REGIME_KINDS, Regime, classify, same_attractor
from .distributed import current_executor
from .params import PARAM_NAMES, BalloonParams, as_params, as_state

__all__ = [
    "SweepSettings",
    "RunSummary",
    "perturbed_starts",
    "run_many",
    "BifurcationResult",
    "bifurcation",
    "ensemble",
    "EnsembleResult",
    "AttractorCatalogue",
    "BasinResult",
    "basin_map",
    "RegimeMapResult",
    "regime_map",
    "PAPER_RANGES",
]

_CACHE_VERSION = 1

#: The paper's bifurcation ranges (Section 4); R_p's stated range 0.6-1.0 excludes its own
#: examples (1.2 and 1.05), so the range around them is a second entry.
PAPER_RANGES: dict[str, tuple[float, float]] = {
    "I": (0.45, 0.55), "C0": (0.35, 0.45), "V_L": (0.7, 0.9), "P_ext": (0.15, 0.31),
    "beta": (0.03, 0.15), "n1": (0.57, 0.61), "rho_L": (0.9, 1.3), "alpha": (0.07, 0.11),
    "E": (5000.0, 25000.0), "g": (0.6, 1.0), "R_p": (0.6, 1.0),
}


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
        from .simulate import MAX_T_SPAN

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


# --------------------------------------------------------------------------------------------
# Encoding summaries for the cache
# --------------------------------------------------------------------------------------------
def _pad(rows: Sequence[np.ndarray], shape_tail: tuple[int, ...]) -> np.ndarray:
    n_max = max([r.shape[0] for r in rows] + [0])
    out = np.full((len(rows), n_max) + shape_tail, np.nan)
    for i, r in enumerate(rows):
        out[i, :r.shape[0]] = r
    return out


def _encode(runs: Sequence[RunSummary]) -> dict[str, np.ndarray]:
    return dict(
        kind=np.array([REGIME_KINDS.index(r.regime.kind) for r in runs], dtype=np.int64),
        period=np.array([r.regime.period for r in runs], dtype=np.int64),
        jumps=np.array([r.regime.jumps for r in runs], dtype=float),
        cycle_time=np.array([r.regime.cycle_time for r in runs], dtype=float),
        tol=np.array([r.regime.tol for r in runs], dtype=float),
        section=_pad([r.regime.section for r in runs], (2,)),
        heights=_pad([r.regime.apex_heights for r in runs], ()),
        sec_tail=_pad([r.section_tail for r in runs], (2,)),
        apex_tail=_pad([r.apex_tail for r in runs], ()),
        final_state=np.array([r.final_state for r in runs]).reshape(-1, 5),
        status=np.array([r.status for r in runs], dtype=np.int64),
        notes=np.array([r.regime.note for r in runs], dtype=str),
    )


#: the arrays of a cache file: dtype kind and number of dimensions (the first is the run)
_CACHE_ARRAYS = {"kind": ("i", 1), "period": ("i", 1), "jumps": ("f", 1), "cycle_time": ("f", 1),
                 "tol": ("f", 1), "section": ("f", 3), "heights": ("f", 2), "sec_tail": ("f", 3),
                 "apex_tail": ("f", 2), "final_state": ("f", 2), "status": ("i", 1),
                 "notes": ("U", 1)}


class CacheFileError(ValueError):
    """A cache file that fails a check (the message says which)."""


def _check_cache_arrays(d: dict[str, np.ndarray], n: int | None) -> None:
    """Raise :class:`CacheFileError` unless ``d`` holds the arrays :func:`_encode` writes, with
    their dtypes and shapes, for ``n`` runs (any number if None)."""
    missing = sorted(set(_CACHE_ARRAYS) - set(d))
    if missing:
        raise CacheFileError(f"arrays {missing} missing")
    runs = d["kind"].shape[0] if d["kind"].ndim == 1 else -1
    if n is not None and runs != n:
        raise CacheFileError(f"{runs} runs, expected {n}")
    for k, (kind, ndim) in _CACHE_ARRAYS.items():
        a = d[k]
        if a.dtype.kind != kind or a.ndim != ndim or a.shape[0] != runs:
            raise CacheFileError(f"{k} has dtype {a.dtype} and shape {a.shape}, expected "
                                 f"{ndim} dimension(s) of kind {kind!r} over {runs} runs")
    for k in ("section", "sec_tail"):
        if d[k].shape[2] != 2:
            raise CacheFileError(f"{k} has shape {d[k].shape}, expected (runs, m, 2)")
    if d["final_state"].shape[1] != 5:
        raise CacheFileError(f"final_state has shape {d['final_state'].shape}, expected (runs, 5)")
    if np.any((d["kind"] < 0) | (d["kind"] >= len(REGIME_KINDS))):
        raise CacheFileError("regime kinds out of range")
    if np.any((d["period"] < 0) | (d["period"] > 10 * MAX_PERIOD)):
        raise CacheFileError("periods out of range")
    if np.any((d["status"] < 0) | (d["status"] >= len(ph.STATUS_NAMES))):
        raise CacheFileError("statuses out of range")


def _decode(d: dict[str, np.ndarray]) -> list[RunSummary]:
    out = []
    for i in range(d["kind"].shape[0]):
        kind = REGIME_KINDS[int(d["kind"][i])]
        sec = d["section"][i]
        sec = sec[~np.isnan(sec[:, 0])] if sec.size else np.empty((0, 2))
        hts = d["heights"][i]
        hts = hts[~np.isnan(hts)] if hts.size else np.empty(0)
        jumps = float(d["jumps"][i])
        if kind in ("periodic", "no_jump"):
            jumps = int(round(jumps))
        reg = Regime(kind, int(d["period"][i]), jumps, sec, hts, float(d["cycle_time"][i]),
                     float(d["tol"][i]), str(d["notes"][i]) if "notes" in d else "")
        st = d["sec_tail"][i]
        st = st[~np.isnan(st[:, 0])] if st.size else np.empty((0, 2))
        at = d["apex_tail"][i]
        at = at[~np.isnan(at)] if at.size else np.empty(0)
        out.append(RunSummary(reg, d["final_state"][i].copy(), st, at, int(d["status"][i])))
    return out


class _Cache:
    """A folder of ``.npz`` files, one per finished unit of a sweep, under a settings key."""

    def __init__(self, root: str | Path | None, key_data: dict[str, Any], resume: bool):
        self.dir = None
        self.resume = resume
        if root is None:
            return
        blob = json.dumps(dict(key_data, version=_CACHE_VERSION), sort_keys=True, default=str)
        key = hashlib.sha1(blob.encode()).hexdigest()[:16]
        self.key = key
        self.dir = Path(root) / key
        self.dir.mkdir(parents=True, exist_ok=True)
        (self.dir / "settings.json").write_text(blob)

    def _path(self, name: str) -> Path:
        return self.dir / f"{name}.npz"

    def load(self, name: str, n: int | None = None) -> list[RunSummary] | None:
        """The ``n`` runs cached under ``name``, or None (not cached, or a file that fails a
        check: then a warning says so and the caller recomputes it)."""
        if self.dir is None or not self.resume:
            return None
        p = self._path(name)
        if not p.exists():
            return None
        try:
            with np.load(p, allow_pickle=False) as z:
                d = {k: z[k] for k in z.files}
            key = str(d.pop("cache_key")) if "cache_key" in d else None
            if key != f"{self.key}/{name}":
                raise CacheFileError(f"its key {key!r} is not this sweep's {self.key}/{name}")
            _check_cache_arrays(d, n)
            return _decode(d)
        except Exception as e:  # noqa: BLE001 - truncated (EOFError), garbled (BadZipFile), ...
            warnings.warn(f"sweep cache: ignoring {p} ({type(e).__name__}: {e}); recomputing it",
                          RuntimeWarning, stacklevel=3)
            return None

    def save(self, name: str, runs: Sequence[RunSummary]) -> None:
        if self.dir is None:
            return
        tmp = self.dir / f".{name}.tmp.npz"
        np.savez(tmp, cache_key=np.array(f"{self.key}/{name}"), **_encode(runs))
        tmp.replace(self._path(name))


def _value_name(v: float) -> str:
    return "v_" + repr(float(v)).replace("-", "m").replace(".", "p")


def _progress_bar(total: int, desc: str, enabled: bool, unit: str = "run"):
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=total, desc=desc, unit=unit, leave=False, dynamic_ncols=True)


# --------------------------------------------------------------------------------------------
# Bifurcation diagrams
# --------------------------------------------------------------------------------------------
@dataclass
class BifurcationResult:
    """Runs over the values of one parameter: ``runs[i][j]`` is start ``j`` at ``values[i]``.

    ``values`` holds only the finished values when the sweep was interrupted.
    """

    param: str
    values: np.ndarray
    runs: list[list[RunSummary]]
    base: BalloonParams
    settings: SweepSettings
    starts: int
    eps: float
    continuation: bool
    wall_time: float = 0.0
    interrupted: bool = False
    n_cached: int = 0

    def kinds(self) -> np.ndarray:
        """``(n_values, starts)`` array of regime kinds."""
        return np.array([[r.regime.kind for r in row] for row in self.runs], dtype=object)

    def labels(self) -> np.ndarray:
        return np.array([[r.regime.label for r in row] for row in self.runs], dtype=object)

    def periodic_fraction(self) -> np.ndarray:
        """Fraction of starts that end periodic, per value."""
        return np.array([np.mean([r.regime.kind == "periodic" for r in row]) for row in self.runs])

    def fractions(self, i: int) -> dict[str, float]:
        """Fractions of the starts at value ``i`` ending in each regime label."""
        labs = [r.regime.label for r in self.runs[i]]
        return {lab: labs.count(lab) / len(labs) for lab in sorted(set(labs))}

    def interval_summary(self, a: float, b: float) -> dict[str, Any]:
        """Over values in ``[a, b]``: the fraction of (value, start) runs that are periodic,
        chaotic, at rest, ... and the number of values."""
        sel = [i for i, v in enumerate(self.values) if a - 1e-12 <= v <= b + 1e-12]
        kinds = [r.regime.kind for i in sel for r in self.runs[i]]
        n = len(kinds)
        return dict(a=a, b=b, n_values=len(sel), n_runs=n,
                    **{k: (kinds.count(k) / n if n else float("nan")) for k in REGIME_KINDS})

    def to_json(self) -> dict[str, Any]:
        return dict(
            param=self.param, values=self.values.tolist(), base=self.base._asdict(),
            settings=asdict(self.settings), starts=self.starts, eps=self.eps,
            continuation=self.continuation, wall_time=self.wall_time,
            interrupted=self.interrupted,
            runs=[[dict(r.regime.to_dict(), status=r.status,
                        final_state=r.final_state.tolist(),
                        apex_tail=r.apex_tail.tolist(),
                        section_tail=r.section_tail.tolist()) for r in row]
                  for row in self.runs])


def _check_param(param: str) -> None:
    if param not in PARAM_NAMES:
        raise ValueError(f"unknown parameter {param!r}; valid names: {', '.join(PARAM_NAMES)}")


def bifurcation(param: str, values: Sequence[float], *, base: BalloonParams | None = None,
                starts: int = 1, eps: float = 1e-9, seed: int = 0, state0=None,
                continuation: bool = False, settings: SweepSettings | None = None,
                cache_dir: str | Path | None = None, resume: bool = False,
                progress: bool = True, block_rows: int = 64,
                executor=None) -> BifurcationResult:
    """Sweep ``param`` over ``values``, ``starts`` runs per value.

    Without ``continuation`` every value starts from ``state0`` (default: the default initial
    state) and its ``starts - 1`` perturbations (:func:`perturbed_starts`); all runs of a block
    go to both cores together. With ``continuation`` each start carries its final state on to
    the next value, as an experiment sweeping a knob would; the values then run in order (the
    starts of one value in parallel).

    The blocks run on ``executor`` (default: :func:`~.distributed.current_executor`); every
    value is cached as soon as its last start finishes, wherever its rows ran.
    """
    _check_param(param)
    ex = executor or current_executor()
    st = settings or SweepSettings()
    b = as_params(base)
    vals = np.asarray(values, dtype=float).ravel()
    if vals.size < 1:
        raise ValueError("need at least one parameter value")
    if starts < 1:
        raise ValueError(f"starts must be >= 1, got {starts}")
    s0 = as_state(state0)
    P_all = [b.replace(**{param: float(v)}).as_array() for v in vals]  # validates every value
    key = dict(kind="bifurcation", param=param, base=b._asdict(), settings=asdict(st),
               starts=starts, eps=eps, seed=seed, state0=s0.tolist(), continuation=continuation,
               values=vals.tolist() if continuation else None)
    cache = _Cache(cache_dir, key, resume)
    S_base = perturbed_starts(starts, s0, eps, seed)
    runs: list[list[RunSummary] | None] = [None] * vals.size
    n_cached = 0
    for i, v in enumerate(vals):
        got = cache.load(_value_name(v), starts)
        if got is not None and len(got) == starts:
            runs[i] = got
            n_cached += 1
    bar = _progress_bar(vals.size * starts, f"bifurcation {param}", progress)
    if bar is not None:
        bar.update(n_cached * starts)
    t_wall = time.perf_counter()
    interrupted = False
    try:
        if continuation:
            S = S_base
            for i, v in enumerate(vals):
                if runs[i] is None:
                    P = np.repeat(P_all[i][None], starts, axis=0)
                    runs[i] = run_many(P, S, st, block=starts, executor=ex)
                    cache.save(_value_name(v), runs[i])
                    if bar is not None:
                        bar.update(starts)
                S = np.array([r.final_state for r in runs[i]])
        else:
            todo = [i for i in range(vals.size) if runs[i] is None]
            per_block = max(1, block_rows // starts) * starts
            units = [(np.repeat(P_all[i][None], starts, axis=0), S_base) for i in todo]

            def finished(u: int, got: list[RunSummary]) -> None:
                runs[todo[u]] = got
                cache.save(_value_name(vals[todo[u]]), got)

            _run_units(units, st, per_block, finished, bar, ex)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t_wall
    done = [i for i in range(vals.size) if runs[i] is not None]
    if continuation:  # only the unbroken chain from the first value counts
        done = done[:next((n for n, i in enumerate(done) if i != n), len(done))]
    return BifurcationResult(param, vals[done], [runs[i] for i in done], b, st, starts, eps,
                             continuation, wall, interrupted or len(done) < vals.size, n_cached)


# --------------------------------------------------------------------------------------------
# Ensembles of nearby starts and the attractors they reach
# --------------------------------------------------------------------------------------------
class AttractorCatalogue:
    """Distinct attractors met in a set of runs: periodic orbits told apart by their section
    points (:func:`~.analysis.same_attractor`); ``chaotic``, ``rest``, ``failed`` one each."""

    def __init__(self, tol: float = 1e-3):
        self.tol = tol
        self.regimes: list[Regime] = []
        self.counts: list[int] = []

    def index(self, reg: Regime) -> int:
        for i, known in enumerate(self.regimes):
            if same_attractor(known, reg, self.tol):
                self.counts[i] += 1
                return i
        self.regimes.append(reg)
        self.counts.append(1)
        return len(self.regimes) - 1

    def name(self, i: int) -> str:
        reg = self.regimes[i]
        if reg.kind == "periodic":
            h = ", ".join(f"{x:.3f}" for x in reg.apex_heights[:4])
            more = ", ..." if reg.apex_heights.size > 4 else ""
            return f"{reg.label}: apexes {h}{more}"
        return reg.label

    def ordered(self) -> list[int]:
        """Indices by descending count."""
        return sorted(range(len(self.regimes)), key=lambda i: -self.counts[i])


@dataclass
class EnsembleResult:
    """Runs from nearby starts at one parameter set, grouped by the attractor reached."""

    params: BalloonParams
    settings: SweepSettings
    eps: float
    runs: list[RunSummary]
    catalogue: AttractorCatalogue
    which: np.ndarray  # attractor index of each run

    def fractions(self) -> list[tuple[str, float, Regime]]:
        n = len(self.runs)
        return [(self.catalogue.name(i), self.catalogue.counts[i] / n, self.catalogue.regimes[i])
                for i in self.catalogue.ordered()]

    def kind_fractions(self) -> dict[str, float]:
        kinds = [r.regime.kind for r in self.runs]
        return {k: kinds.count(k) / len(kinds) for k in REGIME_KINDS if k in kinds}


def ensemble(params: BalloonParams | None = None, *, starts: int = 32, eps: float = 1e-9,
             seed: int = 0, state0=None, settings: SweepSettings | None = None,
             executor=None) -> EnsembleResult:
    """``starts`` runs from :func:`perturbed_starts` at one parameter set, run in parallel
    (on ``executor``, default :func:`~.distributed.current_executor`)."""
    st = settings or SweepSettings()
    p = as_params(params)
    S = perturbed_starts(starts, state0, eps, seed)
    P = np.repeat(p.as_array()[None], starts, axis=0)
    runs = run_many(P, S, st, block=max(starts, 1), executor=executor)
    cat = AttractorCatalogue()
    which = np.array([cat.index(r.regime) for r in runs])
    return EnsembleResult(p, st, eps, runs, cat, which)


# --------------------------------------------------------------------------------------------
# Basin of attraction and two-parameter regime maps
# --------------------------------------------------------------------------------------------
@dataclass
class BasinResult:
    """Attractor index reached from each initial ``(y0, r0)`` (``ydot0 = rdot0 = phi0 = 0``)."""

    params: BalloonParams
    y0: np.ndarray
    r0: np.ndarray
    which: np.ndarray  # (len(y0), len(r0)) attractor index, -1 where not computed
    catalogue: AttractorCatalogue
    settings: SweepSettings
    wall_time: float = 0.0
    interrupted: bool = False


def basin_map(params: BalloonParams | None = None, y0: Sequence[float] | None = None,
              r0: Sequence[float] | None = None, *, settings: SweepSettings | None = None,
              cache_dir: str | Path | None = None, resume: bool = False,
              progress: bool = True, executor=None) -> BasinResult:
    """Which attractor each initial ``(y0, r0)`` reaches, the balloon released from rest with
    ``phi0 = 0``. Rows of the grid (one ``y0`` each) are cached and resumable."""
    st = settings or SweepSettings(t_end=4000.0, transient=2500.0, keep=50)
    p = as_params(params)
    y0 = np.linspace(1.2, 4.0, 48) if y0 is None else np.asarray(y0, float)
    r0 = np.linspace(0.8, 1.6, 48) if r0 is None else np.asarray(r0, float)
    cache = _Cache(cache_dir, dict(kind="basin", params=p._asdict(), settings=asdict(st),
                                   y0=y0.tolist(), r0=r0.tolist()), resume)
    cat = AttractorCatalogue()
    which = np.full((y0.size, r0.size), -1, dtype=np.int64)
    bar = _progress_bar(y0.size * r0.size, "basin map", progress)
    t_wall = time.perf_counter()
    interrupted = False
    pa = p.as_array()
    # rows of several y0 per block keep both cores busy
    rows_per_block = max(1, 64 // max(r0.size, 1))
    results: dict[int, list[RunSummary]] = {}
    for i in range(y0.size):
        c = cache.load(f"row_{i}", r0.size)
        if c is not None and len(c) == r0.size:
            results[i] = c
    if bar is not None:
        bar.update(len(results) * r0.size)
    need = [i for i in range(y0.size) if i not in results]
    units = [(np.repeat(pa[None], r0.size, axis=0),
              np.array([[y0[i], 0.0, rr, 0.0, 0.0] for rr in r0])) for i in need]

    def finished(u: int, got: list[RunSummary]) -> None:
        results[need[u]] = got
        cache.save(f"row_{need[u]}", got)

    try:
        _run_units(units, st, rows_per_block * r0.size, finished, bar, executor)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
    # the catalogue in row order, whatever order the rows finished in
    for i in sorted(results):
        which[i] = [cat.index(r.regime) for r in results[i]]
    return BasinResult(p, y0, r0, which, cat, st, time.perf_counter() - t_wall, interrupted)


@dataclass
class RegimeMapResult:
    """Regime of each cell of a two-parameter grid: ``period[i, j]`` (beats; 0 if not periodic)
    and ``kind[i, j]`` for ``x = xs[j]``, ``y = ys[i]``."""

    base: BalloonParams
    x_name: str
    xs: np.ndarray
    y_name: str
    ys: np.ndarray
    kind: np.ndarray  # (ny, nx) of REGIME_KINDS strings, "" where not computed
    period: np.ndarray  # (ny, nx) int
    jumps: np.ndarray  # (ny, nx)
    settings: SweepSettings
    wall_time: float = 0.0
    interrupted: bool = False
    #: ``(ny, nx)``: the cell's starts ended in regimes of different labels (kind, period,
    #: jumps); all False with one start per cell
    multistable: np.ndarray | None = None
    #: ``(ny, nx, starts)`` regime labels of every start ("" where not computed)
    labels: np.ndarray | None = None


def regime_map(x_name: str, xs: Sequence[float], y_name: str, ys: Sequence[float], *,
               base: BalloonParams | None = None, state0=None,
               settings: SweepSettings | None = None, cache_dir: str | Path | None = None,
               resume: bool = False, progress: bool = True, executor=None, starts: int = 1,
               eps: float = 1e-9) -> RegimeMapResult:
    """The regime from ``state0`` at every ``(x, y)`` of a grid of two parameters, in parallel
    blocks of grid rows (cached and resumable per row). With ``starts > 1`` every cell also
    runs ``starts - 1`` perturbed starts (:func:`perturbed_starts`, ``eps``): ``kind``,
    ``period`` and ``jumps`` stay those of ``state0`` itself, ``multistable`` marks the cells
    whose starts disagree and ``labels`` holds every start's regime."""
    from .params import check_number

    starts = int(check_number("starts", starts, integer=True, low=1))
    eps = float(check_number("eps", eps, low=0))
    _check_param(x_name)
    _check_param(y_name)
    if x_name == y_name:
        raise ValueError("the two parameters of a regime map must differ")
    st = settings or SweepSettings(t_end=4000.0, transient=2500.0, keep=20)
    b = as_params(base)
    xs = np.asarray(xs, float)
    ys = np.asarray(ys, float)
    s0 = as_state(state0)
    key = dict(kind="regime_map", base=b._asdict(), settings=asdict(st), x=x_name,
               xs=xs.tolist(), y=y_name, ys=ys.tolist(), state0=s0.tolist())
    if starts > 1:  # (one start keeps the key, and so the caches, of before)
        key.update(starts=starts, eps=eps)
    cache = _Cache(cache_dir, key, resume)
    kind = np.full((ys.size, xs.size), "", dtype=object)
    period = np.zeros((ys.size, xs.size), dtype=np.int64)
    jumps = np.zeros((ys.size, xs.size))
    labels = np.full((ys.size, xs.size, starts), "", dtype=object)
    n_row = xs.size * starts
    bar = _progress_bar(n_row * ys.size, "regime map", progress)
    t_wall = time.perf_counter()
    interrupted = False
    rows_per_block = max(1, 64 // max(n_row, 1))
    done: dict[int, list[RunSummary]] = {}
    for i in range(ys.size):
        c = cache.load(f"row_{i}", n_row)
        if c is not None and len(c) == n_row:
            done[i] = c
    if bar is not None:
        bar.update(len(done) * n_row)
    need = [i for i in range(ys.size) if i not in done]
    S0 = np.tile(perturbed_starts(starts, s0, eps), (xs.size, 1))  # cell-major, then start
    units = [(np.repeat(np.array([b.replace(**{x_name: float(x), y_name: float(ys[i])}).as_array()
                                  for x in xs]), starts, axis=0), S0) for i in need]

    def finished(u: int, got: list[RunSummary]) -> None:
        done[need[u]] = got
        cache.save(f"row_{need[u]}", got)

    try:
        _run_units(units, st, rows_per_block * n_row, finished, bar, executor)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
    for i, row in done.items():
        for j in range(xs.size):
            r = row[j * starts]  # the cell's own start, state0
            kind[i, j] = r.regime.kind
            period[i, j] = r.regime.period
            jumps[i, j] = r.regime.jumps
            labels[i, j] = [q.regime.label for q in row[j * starts:(j + 1) * starts]]
    multistable = np.array([[len(set(labels[i, j])) > 1 and "" not in labels[i, j]
                             for j in range(xs.size)] for i in range(ys.size)], dtype=bool)
    return RegimeMapResult(b, x_name, xs, y_name, ys, kind, period, jumps, st,
                           time.perf_counter() - t_wall, interrupted, multistable, labels)
