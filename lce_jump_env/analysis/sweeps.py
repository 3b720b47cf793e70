"""Drivers for many runs: bifurcation diagrams, ensembles of nearby starts, basin and regime maps.

All runs go through the batch kernel of :func:`lce_jump_env.physics.batch_integrate` (events
only, the rows shared dynamically between the cores) in blocks (:mod:`.runs`); each run is
reduced at once to a :class:`~.runs.RunSummary` (its :class:`~.periods.Regime` and short tails
of its Poincare section and apex heights), so memory stays small however many runs a sweep has. The blocks go to an executor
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

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..distributed import current_executor
from ..params import PARAM_NAMES, BalloonParams, as_params, as_state
from .cache import CacheFileError, _Cache, _value_name  # noqa: F401 - CacheFileError: public here
from .periods import REGIME_KINDS, Regime, same_attractor
from .runs import (RunSummary, SweepSettings, _progress_bar, _run_units, perturbed_starts,
                   run_many)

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


#: The paper's bifurcation ranges (Section 4); R_p's stated range 0.6-1.0 excludes its own
#: examples (1.2 and 1.05), so the range around them is a second entry.
PAPER_RANGES: dict[str, tuple[float, float]] = {
    "I": (0.45, 0.55), "C0": (0.35, 0.45), "V_L": (0.7, 0.9), "P_ext": (0.15, 0.31),
    "beta": (0.03, 0.15), "n1": (0.57, 0.61), "rho_L": (0.9, 1.3), "alpha": (0.07, 0.11),
    "E": (5000.0, 25000.0), "g": (0.6, 1.0), "R_p": (0.6, 1.0),
}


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
    from ..params import check_number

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
