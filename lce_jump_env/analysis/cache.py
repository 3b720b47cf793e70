"""The per-unit result cache of the sweeps: :class:`RunSummary` lists encoded as arrays in
``.npz`` files under a key made of every setting that affects the result.

Each file also holds that key, and is checked on loading (the key, every array's dtype and
shape, the number of runs); a file that fails a check (cut short, empty, garbled, from other
settings) is recomputed with a warning.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .. import physics as ph
from .periods import MAX_PERIOD, REGIME_KINDS, Regime
from .runs import RunSummary

_CACHE_VERSION = 1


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
