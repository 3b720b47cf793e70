"""A period-1 policy that adapts to a plant off the model, without a simulator at run time:
identify the plant's parameter offsets from the first beats of its chaos through a table of the
beat that stores the parameter sensitivities, place the identified plant's own orbit from a
table of the family's orbits, and aim the beat table's lookahead and the section LQR at it.

The pieces (all tables computed offline by :mod:`agents.adapt_table` with
:mod:`lce_jump_env.control.identify`; at run time only arrays are read):

- :func:`row_sensitivities`: the successor ``F``, ``J_x`` and ``J_theta`` (``theta`` the 11
  relative parameter offsets) of section states under given actions, by central differences on
  copies of a template snapshot set to those states (:func:`.adaptive.section_template`);
- :class:`IdentTable`: rows along the chaos (``a = 0``) of plants drawn from the family, each
  with ``F``, ``J_x``, ``J_theta`` at the nominal parameters; :meth:`IdentTable.identify` is the
  linear least squares of :func:`.identify.identify` on the residuals ``x'_obs - F - J_x dx``
  of the nearest rows (whitened by the sensor noise carried through the beat and by the row's
  distance, a Gaussian prior of the jitter, its bounds, outlier beats dropped);
- :class:`OrbitTable`: period-1 fixed points ``x*_i`` of parameter sets ``theta_i`` drawn over
  the family, with ``A``, ``B`` and the orbit's sensitivity ``M_i = (I - A_i)^-1 J_theta``;
  :meth:`OrbitTable.orbit` takes the sample nearest in the orbit-shift metric and its
  first-order correction ``x*_i + M_i (theta - theta_i)``;
- :class:`AdaptiveTableLookahead`: the batch controller. For the first ``id_beats`` decisions
  the nominal light (``a = 0``: the chaos shows the plant), then the identification, then fvi's
  lookahead through the beat table with every candidate's prediction corrected by
  ``J_theta theta`` (the table's stored ``J_theta``), reward and value centred on the identified
  orbit, and the section LQR about the identified orbit where the estimated ``q < hold_q``,
  its reference walked toward the plant's orbit of zero steady action (``refine``, as
  :class:`.adaptive.AdaptiveHold`).

It reads the observation only (the section state from the observation: the newest apex height,
``r``, ``rdot``, ``phi``), row by row: a row acts the same in a batch of any size.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from lce_jump_env.plant import OBS_SCALE

from .beattable import _APEX_COLS, _OBS_APEX, BeatTable, TableLookahead
from .identify import N_PARAMS, sensitivities
from .lqr import dlqr
from .section import DEVIATION_WEIGHTS

__all__ = ["row_sensitivities", "IdentTable", "OrbitTable", "AdaptiveTableLookahead",
           "table_jtheta", "SECTION_WEIGHTS"]

#: the deviation scales of the apex section (y, r, rdot, phi)
SECTION_WEIGHTS = DEVIATION_WEIGHTS[_APEX_COLS]


def row_sensitivities(config: Any, template: dict[str, np.ndarray], X: np.ndarray,
                      actions: np.ndarray, params: np.ndarray | None = None, *,
                      jx: bool = True, chunk: int = 2000) -> dict[str, np.ndarray]:
    """``F`` (n, 4), ``Jx`` (n, 4, 4), ``Jt`` (n, 4, 11) and ``ok`` (n,) of section states
    ``X`` (n, 4) under ``actions`` (n,), each row's parameters ``params`` (n, 11; default the
    template's nominal ones; ``Jt`` is the derivative in the relative offsets about them), on
    copies of the one-row snapshot ``template`` set to each state (in chunks of ``chunk``)."""
    from .adaptive import section_template

    X = np.asarray(X, np.float64).reshape(-1, 4)
    n = len(X)
    nom = np.asarray(template["PB"][0], np.float64)
    U = np.asarray(actions, np.float64).reshape(n)
    out = {"F": np.zeros((n, 4)), "Jx": np.zeros((n, 4, 4)), "Jt": np.zeros((n, 4, N_PARAMS)),
           "ok": np.zeros(n, bool)}
    for i0 in range(0, n, chunk):
        idx = np.arange(i0, min(n, i0 + chunk))
        snap = section_template({k: np.repeat(np.asarray(v)[:1], idx.size, 0)
                                 for k, v in template.items()}, config, X[idx])
        p = nom if params is None else np.asarray(params, np.float64)[idx]
        s = sensitivities(config, snap, U[idx], p, jx=jx, ja=False)
        out["F"][idx], out["Jx"][idx], out["Jt"][idx], out["ok"][idx] = s.f, s.Jx, s.Jtheta, s.ok
    return out


def table_jtheta(config: Any, template: dict[str, np.ndarray], table: BeatTable,
                 cands: np.ndarray, chunk: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """``J_theta`` (n, C, 4, 11) of every row and candidate of a beat table, and the largest
    difference (n, C) between the recomputed successor and the stored ``F`` (a check that the
    template reproduces the rows' beats)."""
    c = np.asarray(cands, np.float32).astype(np.float64)
    n, C = len(table), c.size
    Jt = np.zeros((n, C, 4, N_PARAMS))
    err = np.zeros((n, C))
    for i0 in range(0, n, chunk):
        idx = np.arange(i0, min(n, i0 + chunk))
        s = row_sensitivities(config, template, np.repeat(table.X[idx], C, 0),
                              np.tile(c, idx.size), jx=False, chunk=chunk * C)
        Jt[idx] = s["Jt"].reshape(idx.size, C, 4, N_PARAMS)
        err[idx] = np.where(s["ok"], np.abs(s["F"] - table.F[idx].reshape(-1, 4)).max(1),
                            np.inf).reshape(idx.size, C)
    return Jt, err


def _f16(a: np.ndarray) -> np.ndarray:
    """What is stored is what acts: float16 storage, float64 arithmetic."""
    return np.clip(np.asarray(a, np.float64), -6.0e4, 6.0e4).astype(np.float16).astype(np.float64)


class IdentTable:
    """Rows ``(x_i, F_i, J_x, J_theta)`` of the beat under ``a = 0`` at the nominal parameters
    along the chaos of the family's plants, and the identification of ``theta`` from observed
    beats under ``a = 0`` (see the module docstring)."""

    def __init__(self, X: np.ndarray, F: np.ndarray, Jx: np.ndarray, Jt: np.ndarray,
                 ok: np.ndarray):
        from scipy.spatial import cKDTree

        X = np.asarray(X, np.float64)
        n = len(X)
        if X.shape != (n, 4) or n == 0 or np.shape(F) != (n, 4) or np.shape(Jx) != (n, 4, 4) \
                or np.shape(Jt) != (n, 4, N_PARAMS) or np.shape(ok) != (n,):
            raise ValueError(f"IdentTable: X {X.shape}, F {np.shape(F)}, Jx {np.shape(Jx)}, "
                             f"Jt {np.shape(Jt)}, ok {np.shape(ok)} do not fit n rows: expected "
                             f"(n, 4), (n, 4), (n, 4, 4), (n, 4, 11), (n,)")
        keep = np.asarray(ok, bool)
        self.X = X[keep]
        self.F = np.asarray(F, np.float32)[keep].astype(np.float64)
        self.Jx, self.Jt = _f16(np.asarray(Jx)[keep]), _f16(np.asarray(Jt)[keep])
        if not all(np.isfinite(a).all() for a in (self.X, self.F, self.Jx, self.Jt)):
            raise ValueError("IdentTable: the rows must be finite")
        self.tree = cKDTree(self.X / SECTION_WEIGHTS)

    def __len__(self) -> int:
        return len(self.X)

    def arrays(self) -> dict[str, np.ndarray]:
        """The rows at their storage precision (for ``np.savez``)."""
        return {"X": self.X, "F": self.F.astype(np.float32), "Jx": self.Jx.astype(np.float16),
                "Jt": self.Jt.astype(np.float16), "ok": np.ones(len(self.X), bool)}

    def identify(self, x: np.ndarray, y: np.ndarray, jitter: float, noise: float = 0.0,
                 outlier: float = 5.0, passes: int = 3) -> np.ndarray:
        """``theta`` (11,) of one plant from its beats ``x_k -> y_k`` (N, 4) under ``a = 0``:
        the bounded linear least squares on the scaled residuals of the nearest rows,
        whitened by ``R + J_x R J_x^T`` (``R`` the sensor's variance at ``noise`` observation
        scales) and ``(d^2 / 2)^2`` (``d`` the scaled distance to the row: what the row's
        linearisation misses), with the prior ``theta_i ~ N(0, jitter^2 / 3)`` and bounds
        ``|theta_i| <= jitter``; beats whose residual after the fit exceeds ``outlier`` times
        the median are dropped (``passes`` fits)."""
        from scipy.optimize import lsq_linear

        w = SECTION_WEIGHTS
        x, y = np.asarray(x, np.float64).reshape(-1, 4), np.asarray(y, np.float64).reshape(-1, 4)
        good = np.isfinite(x).all(1) & np.isfinite(y).all(1)
        x, y = x[good], y[good]
        if len(x) == 0 or jitter <= 0:
            return np.zeros(N_PARAMS)
        dist, j = self.tree.query(x / w)
        pred = self.F[j] + (self.Jx[j] * (x - self.X[j])[:, None, :]).sum(-1)
        r = (y - pred) / w
        Jt = self.Jt[j] / w[:, None]
        Jxs = self.Jx[j] / w[:, None] * w[None, :]
        R = np.diag((max(noise, 0.0) * OBS_SCALE[[_OBS_APEX, 2, 3, 4]] / w) ** 2)
        C = (R + 1e-8 * np.eye(4))[None] + Jxs @ R @ Jxs.transpose(0, 2, 1) \
            + ((0.5 * dist ** 2) ** 2)[:, None, None] * np.eye(4)
        L = np.linalg.cholesky(np.linalg.inv(C)).transpose(0, 2, 1)
        rw = np.einsum("nij,nj->ni", L, r)
        Jw = np.einsum("nij,njk->nik", L, Jt)
        sd = float(jitter) / np.sqrt(3.0)
        m = np.ones(len(x), bool)
        theta = np.zeros(N_PARAMS)
        for _ in range(passes):
            A = np.vstack([Jw[m].reshape(-1, N_PARAMS) * sd, np.eye(N_PARAMS)])
            b = np.concatenate([rw[m].ravel(), np.zeros(N_PARAMS)])
            sol = lsq_linear(A, b, bounds=(-np.sqrt(3.0), np.sqrt(3.0)), method="bvls")
            theta = sol.x * sd
            res = np.linalg.norm(rw - np.einsum("nij,j->ni", Jw, theta), axis=1)
            m = res <= outlier * max(float(np.median(res)), 1e-12)
        return theta


class OrbitTable:
    """Period-1 fixed points of parameter sets drawn over the family (see the module
    docstring): ``theta`` (n, 11), ``x`` (n, 4), ``A`` (n, 4, 4), ``B`` (n, 4), ``M`` (n, 4,
    11) the orbit's sensitivity to ``theta`` at each."""

    def __init__(self, theta: np.ndarray, x: np.ndarray, A: np.ndarray, B: np.ndarray,
                 M: np.ndarray):
        from scipy.spatial import cKDTree

        n = len(theta)
        if np.shape(theta) != (n, N_PARAMS) or n == 0 or np.shape(x) != (n, 4) \
                or np.shape(A) != (n, 4, 4) or np.shape(B) != (n, 4) \
                or np.shape(M) != (n, 4, N_PARAMS):
            raise ValueError("OrbitTable: theta (n, 11), x (n, 4), A (n, 4, 4), B (n, 4), "
                             "M (n, 4, 11) expected")
        self.theta, self.x = np.asarray(theta, np.float64), np.asarray(x, np.float64)
        self.A, self.B, self.M = (np.asarray(v, np.float64) for v in (A, B, M))
        if not all(np.isfinite(a).all() for a in (self.theta, self.x, self.A, self.B, self.M)):
            raise ValueError("OrbitTable: the arrays must be finite")
        i0 = int(np.argmin(np.abs(self.theta).max(1)))
        #: the metric: the first-order orbit shift (scaled) of the sample nearest the model
        self.Z = (self.M[i0] / SECTION_WEIGHTS[:, None]).T
        self.tree = cKDTree(self.theta @ self.Z)

    def __len__(self) -> int:
        return len(self.theta)

    def arrays(self) -> dict[str, np.ndarray]:
        return {"theta": self.theta, "x": self.x, "A": self.A, "B": self.B, "M": self.M}

    def orbit(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x*, A, B)`` of parameter offsets ``theta`` (m, 11): the nearest sample's orbit
        with its first-order correction, and its Jacobians."""
        th = np.atleast_2d(np.asarray(theta, np.float64))
        _, i = self.tree.query(th @ self.Z)
        x = self.x[i] + np.einsum("nij,nj->ni", self.M[i], th - self.theta[i])
        return x, self.A[i].copy(), self.B[i].copy()


class AdaptiveTableLookahead(TableLookahead):
    """The batch controller of the adaptive table policy (see the module docstring): the
    nominal light for ``id_beats`` decisions, then the identification (:class:`IdentTable`)
    and the identified orbit (:class:`OrbitTable`), then the beat table's lookahead corrected
    by ``J_theta theta`` and aimed at that orbit, the section LQR of the identified orbit's
    Jacobians where the estimated ``q < hold_q``; ``refine`` moves the LQR's reference each
    beat by ``refine`` times its gap to ``x - v a`` (``v = (I - A)^-1 B``) while ``|a| <
    0.5``. For :func:`lce_jump_env.control.controllers.rollout`."""

    def __init__(self, table: BeatTable, jtheta: np.ndarray, fvi: Any, ident: IdentTable,
                 orbits: OrbitTable, jitter: float, id_beats: int = 30, hold_q: float = 1.0,
                 refine: float = 0.0, sensor_noise: float | None = None, q: float = 1.0,
                 r: float = 1e-4, depth: int = 1):
        super().__init__(table, fvi, hold_q, None)
        if depth not in (1, 2):
            raise ValueError(f"AdaptiveTableLookahead: depth must be 1 or 2, got {depth!r}")
        self.depth = int(depth)
        if not self.apex:
            raise ValueError("AdaptiveTableLookahead acts on the apex section (an fvi model "
                             "of decision='apex')")
        C = table.n_candidates
        if np.shape(jtheta) != (len(table), C, 4, N_PARAMS):
            raise ValueError(f"AdaptiveTableLookahead: J_theta {np.shape(jtheta)} does not fit "
                             f"the table's {len(table)} rows of {C} candidates")
        self.jtheta = _f16(jtheta)
        self.ident, self.orbits = ident, orbits
        self.jitter, self.id_beats = float(jitter), int(id_beats)
        self.refine, self.noise = float(refine), float(sensor_noise or 0.0)
        self.q_lqr, self.r_lqr = float(q), float(r)
        self.reset([])

    def reset(self, seeds: Sequence[int]) -> None:
        n = len(seeds)
        self.n, self.k = n, 0
        self.hist: list[np.ndarray] = []
        self.theta = np.zeros((n, N_PARAMS))
        self.xs = np.tile(self.fvi.rew.xs, (n, 1))
        self.x_ref = self.xs.copy()
        self.K = np.tile(self.fvi.K, (n, 1))
        self.v = np.zeros((n, 4))
        self.a_prev = np.zeros(n)

    def _identify(self) -> None:
        H = np.stack(self.hist)  # (k + 1, n, 4)
        for g in range(self.n):
            self.theta[g] = self.ident.identify(H[:-1, g], H[1:, g], self.jitter, self.noise)
        x, A, B = self.orbits.orbit(self.theta)
        self.xs, self.x_ref = x.copy(), x.copy()
        for g in range(self.n):
            K, _ = dlqr(A[g], B[g][:, None], self.q_lqr * np.eye(4), np.array([[self.r_lqr]]))
            self.K[g] = K.ravel()
        self.v = np.linalg.solve(np.eye(4)[None] - A, B[:, :, None])[:, :, 0]

    def _q(self, X: np.ndarray, xs: np.ndarray) -> np.ndarray:
        rew = self.fvi.rew
        d = X - xs
        return np.einsum("...i,ij,...j->...", d, rew.P, d) / rew.rho

    def _predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The corrected predictions (m, C, 4) of section states ``x`` (m, 4) of the rows of
        ``theta`` (m, 11), and whether their beats were simulated."""
        _, j = self.table.tree.query(x / self.table.scale)
        Xn, ok, _ = self.table.predict(x)
        return Xn + np.einsum("ncij,nj->nci", self.jtheta[j], self.theta_rows), ok

    def _reward_value(self, X: np.ndarray, xs: np.ndarray, value: bool = True) -> np.ndarray:
        """``r(X) (+ gamma V(X))`` of states ``X`` (m, C, 4) about the orbits ``xs`` (m, 4)."""
        from .mlp import mlp_forward

        fv, rew = self.fvi, self.fvi.rew
        d = X - xs[:, None, :]
        qv = np.einsum("nci,ij,ncj->nc", d, rew.P, d) / rew.rho
        out = np.exp(-qv)
        if value:
            F = np.concatenate([d / rew.scale, np.log(qv + 1e-6)[..., None] / 5.0], axis=-1)
            out = out + fv.gamma * mlp_forward(np.nan_to_num(F.reshape(-1, 5)).astype(np.float32),
                                               fv._layers).reshape(qv.shape)
        out[~np.isfinite(out)] = -np.inf
        return out

    def choice(self, x: np.ndarray) -> np.ndarray:
        """The candidate of the best ``r + gamma V`` of the corrected predictions, both about
        the identified orbit (``depth=2``: ``r(x_1) + gamma max (r(x_2) + gamma V(x_2))``
        over every pair of candidates)."""
        fv = self.fvi
        m, C = len(x), self.table.n_candidates
        self.theta_rows = self.theta
        X1, ok1 = self._predict(x)
        if self.depth == 1:
            Q = self._reward_value(X1, self.xs)
        else:
            self.theta_rows = np.repeat(self.theta, C, 0)
            X2, ok2 = self._predict(X1.reshape(-1, 4))
            v2 = self._reward_value(X2, np.repeat(self.xs, C, 0))
            v2[~ok2] = -np.inf
            Q = self._reward_value(X1, self.xs, value=False) + fv.gamma * v2.max(1).reshape(m, C)
            Q[~np.isfinite(X1).all(-1)] = -np.inf
        Q[~ok1] = -np.inf
        return np.argmax(Q, axis=1)

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        x = self.section_state(obs)
        if x.shape[0] != self.n:
            raise RuntimeError(f"AdaptiveTableLookahead: reset(seeds) for {x.shape[0]} envs "
                               f"must start the episodes")
        self.hist.append(x.copy())
        if self.k < self.id_beats:
            a = np.zeros(self.n)
        else:
            if self.k == self.id_beats:
                self._identify()
            if self.refine > 0:
                u = -((x - self.x_ref) * self.K).sum(1)
                near = (np.abs(u) < 0.5) & (self._q(x, self.x_ref) < self.hold_q)
                est = x - self.v * self.a_prev[:, None]
                self.x_ref[near] += self.refine * (est[near] - self.x_ref[near])
            a = self.fvi.cands[self.choice(x)].astype(np.float64)
            if self.hold_q > 0:
                near = self._q(x, self.x_ref) < self.hold_q
                lqr = np.clip(-((x - self.x_ref) * self.K).sum(-1), -1.0, 1.0)
                a = np.where(near, lqr, a)
        self.k += 1
        a = a.astype(np.float32).astype(np.float64)
        self.a_prev = a
        return a[:, None]
