"""A tabulated local-linear model of the one-beat map, and the policy that looks ahead through it
(what :mod:`agents.tabulate` builds): fitted value iteration's lookahead without the simulator.

:class:`~agents.lib.lookahead.FVIController` reaches period 1 from the chaos by simulating each
of its 21 candidate actions for one beat from the env's exact state and taking the best
``r + gamma V``. A policy cannot simulate; a global learned model of the beat is not accurate
enough (the lookahead needs about 1e-4, and the map stretches by up to 40 per beat). Here the
beat is tabulated instead, on the states where it matters (those the controller visits outside
the LQR's window, gathered as in DAgger):

- each row holds a section state ``x_i = (y, ydot, r, phi)`` at a maximum of ``r``, its exact
  successors ``F(x_i, a_c)`` under every candidate ``a_c`` and their Jacobians
  ``J_ic = dF/dx (x_i, a_c)`` (finite differences, ``eps``), from copies of the env's batch;
- the prediction of a sensed state ``x`` is ``F(x_i, a_c) + J_ic (x - x_i)`` at its nearest row
  (a k-d tree on the state scaled by ``scale``), for every candidate at once;
- the policy (:class:`TableLookahead`) takes the best ``r + gamma V`` of the predictions (the
  value ``V`` and the reward of the fvi model it was built from), and the section LQR where the
  sensed ``q < hold_q``, as ``fvi_lqr`` does. It reads the observation only.

The first-order correction is what makes a finite table usable in a map that stretches by up
to 40 per beat (the rows lie about 1e-2 apart in the scaled state). Storage: ``x_i`` float64, ``F`` float32, ``J`` float16 (the
policy acts on exactly what is stored). A row of a batch acts the same in a batch of any size:
the tree's query and every sum are per row.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lce_jump_env.plant import OBS_CENTER, OBS_SCALE, SECTION_IDX

__all__ = ["BeatTable", "TableLookahead", "table_rows", "save_rows", "best_candidate",
           "TABLE_FILE"]

TABLE_FILE = "table.npz"
_FIELDS = ("X", "F", "J", "ok")
_J_MAX = 6.0e4


def table_rows(snap: dict[str, np.ndarray], settings: Any, cands: np.ndarray, eps: float = 1e-5,
               rows: int = 256) -> dict[str, np.ndarray]:
    """The table rows of the states of a :meth:`~lce_jump_env.plant.BalloonBatch.snapshot` at
    maxima of ``r``: ``X`` (n, 4), the successors ``F`` (n, C, 4), their Jacobians ``J``
    (n, C, 4, 4) by forward differences of step ``eps`` in each section coordinate, and ``ok``
    (n, C), every one of the five beats simulated without a numerical failure."""
    from .lookahead import OneBeat

    beat = OneBeat(settings, np.asarray(cands, np.float32), rows=rows)
    X = snap["S"][:, SECTION_IDX].copy()
    F0, ok = beat(snap)
    J = np.empty(F0.shape + (4,))
    for k, col in enumerate(SECTION_IDX):
        moved = {key: v.copy() for key, v in snap.items()}
        moved["S"][:, col] += eps
        Fk, okk = beat(moved)
        J[..., k] = (Fk - F0) / eps
        ok &= okk
    ok &= np.isfinite(F0).all(-1) & np.isfinite(J).all((-1, -2))
    return {"X": X, "F": np.nan_to_num(F0), "J": np.nan_to_num(J), "ok": ok}


def save_rows(path: str | Path, rows: dict[str, np.ndarray], **extra: np.ndarray) -> None:
    """Write table rows at the precision the policy acts on (``X`` float64, ``F`` float32,
    ``J`` float16, clipped to its range), compressed; to a temporary name first, so a killed
    job leaves no broken file."""
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez_compressed(tmp, X=np.asarray(rows["X"], np.float64),
                        F=np.asarray(rows["F"]).astype(np.float32),
                        J=np.clip(rows["J"], -_J_MAX, _J_MAX).astype(np.float16),
                        ok=np.asarray(rows["ok"], bool), **extra)
    tmp.replace(path)


class BeatTable:
    """Rows ``(x_i, F(x_i, a_c), J_ic)`` and the local-linear prediction of the beat from the
    nearest row (see the module docstring)."""

    def __init__(self, X: np.ndarray, F: np.ndarray, J: np.ndarray, ok: np.ndarray,
                 scale: np.ndarray):
        X = np.asarray(X, np.float64)
        n = len(X)
        if X.ndim != 2 or X.shape[1] != 4 or n == 0:
            raise ValueError(f"BeatTable: X must be (n >= 1, 4) section states, got {X.shape}")
        F, J, ok = np.asarray(F), np.asarray(J), np.asarray(ok, bool)
        C = F.shape[1] if F.ndim == 3 else -1
        if F.shape != (n, C, 4) or J.shape != (n, C, 4, 4) or ok.shape != (n, C):
            raise ValueError(f"BeatTable: F {F.shape}, J {J.shape}, ok {ok.shape} do not fit "
                             f"{n} rows of C candidates: expected (n, C, 4), (n, C, 4, 4), (n, C)")
        scale = np.asarray(scale, np.float64)
        if scale.shape != (4,) or not (np.isfinite(scale).all() and (scale > 0).all()):
            raise ValueError(f"BeatTable: scale must be 4 positive numbers, got {scale!r}")
        # what is stored is what acts: the storage precision, in float64 for the arithmetic
        self.X = X
        self.F = F.astype(np.float32).astype(np.float64)
        # |J| beyond float16's range (about 1e-7 of the entries) marks a discontinuity of the
        # beat inside eps (an event that comes or goes), where no linear model holds anyway
        self.J = np.clip(J, -_J_MAX, _J_MAX).astype(np.float16).astype(np.float64)
        if not (np.isfinite(self.F).all() and np.isfinite(self.J).all()):
            raise ValueError("BeatTable: F and J must be finite (failed beats have ok = False)")
        self.ok, self.scale = ok, scale
        from scipy.spatial import cKDTree

        self.tree = cKDTree(X / scale)

    def __len__(self) -> int:
        return len(self.X)

    @property
    def n_candidates(self) -> int:
        return self.F.shape[1]

    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x', ok, dist)``: the predicted successors (m, C, 4) of section states ``x`` (m, 4)
        under every candidate, whether the row's beats were simulated, and the scaled distance
        to the row."""
        x = np.asarray(x, np.float64).reshape(-1, 4)
        dist, j = self.tree.query(x / self.scale)
        d = x - self.X[j]
        # per row: (C, 4, 4) @ (4,), summed over the last axis in a fixed order
        pred = self.F[j] + (self.J[j] * d[:, None, None, :]).sum(-1)
        return pred, self.ok[j], dist

    def save(self, path: str | Path) -> None:
        save_rows(path, {"X": self.X, "F": self.F, "J": self.J, "ok": self.ok},
                  scale=self.scale)

    @classmethod
    def load(cls, path: str | Path) -> "BeatTable":
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"{p} is missing: build a table with python -m agents.tabulate")
        with np.load(p) as d:
            missing = [k for k in (*_FIELDS, "scale") if k not in d.files]
            if missing:
                raise ValueError(f"{p} lacks {missing}: not a table of agents.tabulate")
            return cls(d["X"], d["F"], d["J"], d["ok"], d["scale"])

    @classmethod
    def concat(cls, parts: Sequence[dict[str, np.ndarray]], scale: np.ndarray) -> "BeatTable":
        return cls(*(np.concatenate([p[k] for p in parts]) for k in _FIELDS), scale)


def best_candidate(fvi: Any, Xn: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """``argmax_c r(x'_c) + gamma V(x'_c)`` over the successors ``Xn`` (m, C, 4) of the fvi
    controller ``fvi`` (a failed beat never wins)."""
    Q = fvi.rew(Xn) + fvi.gamma * fvi.value(Xn)
    Q[~ok] = -np.inf
    return np.argmax(Q, axis=1)


class TableLookahead:
    """The batch controller: one-step lookahead through a :class:`BeatTable` on the value of an
    fvi model, the section LQR where the sensed ``q < hold_q`` (for
    :func:`agents.lib.controllers.rollout` and :class:`agents.lib.policies.TablePolicy`). It
    reads the observation only (no ``attach``)."""

    def __init__(self, table: BeatTable, fvi: Any, hold_q: float = 1.0):
        from .lookahead import FVIController

        if not isinstance(fvi, FVIController):
            raise TypeError(f"TableLookahead needs the FVIController of an fvi model, got "
                            f"{type(fvi).__name__}")
        if table.n_candidates != fvi.cands.size:
            raise ValueError(f"the table has {table.n_candidates} candidates, the fvi model "
                             f"{fvi.cands.size}")
        self.table, self.fvi, self.hold_q = table, fvi, float(hold_q)
        if self.hold_q > 0 and fvi.K is None:
            raise ValueError("TableLookahead: hold_q needs the section LQR's gain 'K' in the "
                             "fvi model")

    def reset(self, seeds: Sequence[int]) -> None:
        pass

    @staticmethod
    def section_state(obs: np.ndarray) -> np.ndarray:
        """The section state ``(y, ydot, r, phi)`` the observation shows (unscaled)."""
        o = np.asarray(obs)
        if o.ndim != 2 or o.shape[1] < 5:
            raise ValueError(f"observations of shape (n, >= 5) expected, got {o.shape}")
        c = SECTION_IDX
        return o[:, c].astype(np.float64) * OBS_SCALE[c] + OBS_CENTER[c]

    def choice(self, x: np.ndarray) -> np.ndarray:
        """The index of the candidate the lookahead takes at section states ``x`` (m, 4) (the
        LQR's window aside)."""
        Xn, ok, _ = self.table.predict(x)
        return best_candidate(self.fvi, Xn, ok)

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        fv = self.fvi
        x = self.section_state(obs)
        a = fv.cands[self.choice(x)].astype(np.float64)
        if self.hold_q > 0:
            near = fv.rew.q(x) < self.hold_q
            lqr = np.clip(-((x - fv.rew.xs) * fv.K).sum(-1), -1.0, 1.0)
            a = np.where(near, lqr, a)
        return a[:, None]
