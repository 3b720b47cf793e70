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
  :class:`.adaptive.AdaptiveHold`). Where the nominal model already explains the beats
  (:meth:`IdentTable.nominal_residual` below ``nominal_rms``: a plant on the model, its beats
  seen through sensor noise) the row acts as the nominal table policy does from then on
  (:class:`~.beattable.TableLookahead`: its filter of the section state, one-beat lookahead,
  the section LQR of the nominal orbit): an identification that fits the noise costs more
  than it gains there.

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
           "table_jtheta", "chaos_record", "SECTION_WEIGHTS",
           "FILTER_SD", "filter_model_var", "load_adaptive", "describe"]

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


#: the error (scaled units) of an estimate of phi that is not observed (the tables' prediction)
_PHI_BLIND_SD = 2e-2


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

    def predict(self, x: np.ndarray) -> np.ndarray:
        """The nominal beat under ``a = 0`` of section states ``x`` (m, 4) from the nearest
        rows."""
        x = np.asarray(x, np.float64).reshape(-1, 4)
        _, j = self.tree.query(x / SECTION_WEIGHTS)
        return self.F[j] + (self.Jx[j] * (x - self.X[j])[:, None, :]).sum(-1)

    def nominal_residual(self, x: np.ndarray, y: np.ndarray, blind: bool = False) -> float:
        """The median over the beats ``x_k -> y_k`` (N, 4) under ``a = 0`` of the scaled
        one-beat error of the nominal model (the nearest rows' ``F + J_x dx``): about the
        sensor noise carried through a beat on a plant of the model (6e-3 at ``obs_noise``
        1e-3), 4e-2 and more on plants 2 % off it. ``blind``: ``phi`` was not observed, its
        error does not count. ``inf`` without a finite beat."""
        x, y = np.asarray(x, np.float64).reshape(-1, 4), np.asarray(y, np.float64).reshape(-1, 4)
        good = np.isfinite(x).all(1) & np.isfinite(y).all(1)
        if not good.any():
            return float("inf")
        r = (y[good] - self.predict(x[good])) / SECTION_WEIGHTS
        if blind:
            r = r[:, :3]
        return float(np.median(np.linalg.norm(r, axis=1)))

    def identify(self, x: np.ndarray, y: np.ndarray, jitter: float, noise: float = 0.0,
                 outlier: float = 5.0, passes: int = 3, blind: bool = False) -> np.ndarray:
        """``theta`` (11,) of one plant from its beats ``x_k -> y_k`` (N, 4) under ``a = 0``:
        the bounded linear least squares on the scaled residuals of the nearest rows,
        whitened by ``R + J_x R J_x^T`` (``R`` the sensor's variance at ``noise`` observation
        scales) and ``(d^2 / 2)^2`` (``d`` the scaled distance to the row: what the row's
        linearisation misses), with the prior ``theta_i ~ N(0, jitter^2 / 3)`` and bounds
        ``|theta_i| <= jitter``; beats whose residual after the fit exceeds ``outlier`` times
        the median are dropped (``passes`` fits). ``blind``: ``phi`` was not observed (``x``
        and ``y`` carry an estimate of it), so its residual carries no weight."""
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
        R_in = R.copy()
        if blind:  # phi is the tables' prediction: its error enters through J_x
            R_in[3, 3] = _PHI_BLIND_SD ** 2
        C = (R + 1e-8 * np.eye(4))[None] + Jxs @ R_in @ Jxs.transpose(0, 2, 1) \
            + ((0.5 * dist ** 2) ** 2)[:, None, None] * np.eye(4)
        if blind:  # and its own residual carries no information
            r, Jt, C = r[:, :3], Jt[:, :3], C[:, :3, :3]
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
                 r: float = 1e-4, depth: int = 1,
                 model_var: Sequence[float] | None = None, nominal_rms: float = 0.0,
                 nominal_noise: float | None = None):
        super().__init__(table, fvi, hold_q, None)
        #: the nominal model's one-beat error below which a row acts as the nominal table
        #: policy (0: never), and the sensor noise that policy's filter assumes (None: none)
        self.nominal_rms = float(nominal_rms)
        self.nominal_noise = nominal_noise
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
        # the stored float16 values, widened once (a policy's batches share them)
        self.jtheta = jtheta if jtheta.dtype == np.float64 else _f16(jtheta)
        self.ident, self.orbits = ident, orbits
        self.jitter, self.id_beats = float(jitter), int(id_beats)
        self.refine, self.noise = float(refine), float(sensor_noise or 0.0)
        #: with a sensor model: after the identification the state is estimated by a
        #: :class:`~.beattable.SectionFilter` on the corrected prediction (before it, the
        #: nominal light needs no state; the identification weighs the noise itself)
        self.use_filter = sensor_noise is not None
        self.model_var = filter_model_var(FILTER_SD) if model_var is None else \
            np.asarray(model_var, np.float64)
        self.q_lqr, self.r_lqr = float(q), float(r)
        self.phi0 = float(np.mean(ident.X[:, 3]))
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
        #: the estimate of an unobserved phi: the tables' prediction of the last beat
        self.phi_hat = np.full(n, self.phi0)
        self.blind = np.zeros(n, bool)
        self.filter = None
        #: the rows the nominal model explains (see nominal_rms), and their filter
        self.nominal = np.zeros(n, bool)
        self.nominal_filter = None

    def _identify(self) -> None:
        H = np.stack(self.hist)  # (k + 1, n, 4)
        for g in range(self.n):
            if self.nominal_rms > 0:
                self.nominal[g] = self.ident.nominal_residual(
                    H[:-1, g], H[1:, g], bool(self.blind[g])) < self.nominal_rms
            if not self.nominal[g]:
                self.theta[g] = self.ident.identify(H[:-1, g], H[1:, g], self.jitter,
                                                    self.noise, blind=bool(self.blind[g]))
        x, A, B = self.orbits.orbit(self.theta)
        self.xs, self.x_ref = x.copy(), x.copy()
        for g in range(self.n):
            K, _ = dlqr(A[g], B[g][:, None], self.q_lqr * np.eye(4), np.array([[self.r_lqr]]))
            self.K[g] = K.ravel()
        self.v = np.linalg.solve(np.eye(4)[None] - A, B[:, :, None])[:, :, 0]
        nom = self.nominal
        self.xs[nom], self.x_ref[nom], self.K[nom] = self.fvi.rew.xs, self.fvi.rew.xs, self.fvi.K
        if nom.any() and self.nominal_noise is not None:
            from .beattable import SectionFilter

            phi = self.table.X[:, 3]
            self.nominal_filter = SectionFilter(self.table, self.fvi.cands, self.nominal_noise,
                                                (float(phi.mean()), float(phi.std())),
                                                self.cols)
            self.nominal_filter.reset(self.n)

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

    def choice(self, x: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """The candidate of the best ``r + gamma V`` of the corrected predictions of the
        section states ``x`` of the batch's rows ``rows`` (default all), both about the
        identified orbit (``depth=2``: ``r(x_1) + gamma max (r(x_2) + gamma V(x_2))`` over
        every pair of candidates)."""
        fv = self.fvi
        idx = np.arange(self.n) if rows is None else np.asarray(rows)
        theta, xs = self.theta[idx], self.xs[idx]
        m, C = len(x), self.table.n_candidates
        self.theta_rows = theta
        X1, ok1 = self._predict(x)
        if self.depth == 1:
            Q = self._reward_value(X1, xs)
        else:
            self.theta_rows = np.repeat(theta, C, 0)
            X2, ok2 = self._predict(X1.reshape(-1, 4))
            v2 = self._reward_value(X2, np.repeat(xs, C, 0))
            v2[~ok2] = -np.inf
            Q = self._reward_value(X1, xs, value=False) + fv.gamma * v2.max(1).reshape(m, C)
            Q[~np.isfinite(X1).all(-1)] = -np.inf
        Q[~ok1] = -np.inf
        return np.argmax(Q, axis=1)

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        x = self.section_state(obs)
        if x.shape[0] != self.n:
            raise RuntimeError(f"AdaptiveTableLookahead: reset(seeds) for {x.shape[0]} envs "
                               f"must start the episodes")
        # a phi that reads exactly its scaled centre is not observed: the last prediction
        blind = np.asarray(obs)[:, 4] == 0.0
        self.blind |= blind
        sensed = x.copy()
        x[blind, 3] = self.phi_hat[blind]
        self.hist.append(x.copy())
        if self.k < self.id_beats:
            a = np.zeros(self.n)
        else:
            if self.k == self.id_beats:
                self._identify()
                if self.use_filter:
                    self._start_filter(x, blind)
            if self.filter is not None:
                x = self.filter.update(x, ~blind)
            if self.refine > 0:
                u = -((x - self.x_ref) * self.K).sum(1)
                near = (np.abs(u) < 0.5) & (self._q(x, self.x_ref) < self.hold_q)
                est = x - self.v * self.a_prev[:, None]
                self.x_ref[near] += self.refine * (est[near] - self.x_ref[near])
            near = (self._q(x, self.x_ref) < self.hold_q) if self.hold_q > 0 \
                else np.zeros(self.n, bool)
            a = np.clip(-((x - self.x_ref) * self.K).sum(-1), -1.0, 1.0)
            far = np.flatnonzero(~near & ~self.nominal)  # the lookahead where no LQR acts
            if far.size:
                a[far] = self.fvi.cands[self.choice(x[far], far)]
            if self.nominal.any():
                a[self.nominal] = self._act_nominal(sensed, blind)
        self.k += 1
        a = a.astype(np.float32).astype(np.float64)
        self.a_prev = a
        if self.filter is not None:
            self.filter.record(a)
        elif self.blind.any():
            self._predict_phi(x, a)
        return a[:, None]

    def _act_nominal(self, sensed: np.ndarray, blind: np.ndarray) -> np.ndarray:
        """The nominal table policy's actions (:meth:`~.beattable.TableLookahead.act_batch`,
        the same arithmetic) of the nominal rows, on their sensed states (their filter's
        estimates with ``nominal_noise``; the filter keeps every row, each on its own)."""
        from .beattable import best_candidate

        fv, nom = self.fvi, self.nominal
        if self.nominal_filter is not None:
            x = self.nominal_filter.update(sensed, ~blind)[nom]
        else:
            x = sensed[nom].copy()
            x[blind[nom], 3] = self.phi_hat[nom][blind[nom]]
        Xn, ok, _ = self.table.predict(x)
        a = fv.cands[best_candidate(fv, Xn, ok)].astype(np.float64)
        if self.hold_q > 0:
            near = fv.rew.q(x) < self.hold_q
            a = np.where(near, np.clip(-((x - fv.rew.xs) * fv.K).sum(-1), -1.0, 1.0), a)
        if self.nominal_filter is not None:
            full = np.zeros(self.n)
            full[nom] = a
            self.nominal_filter.record(full)
        return a

    def _start_filter(self, x: np.ndarray, blind: np.ndarray) -> None:
        """The filter on the beat table corrected by the identified ``theta``, from the
        current reading (an unobserved ``phi``: the tables' prediction so far)."""
        from .beattable import SectionFilter

        f = SectionFilter(_Corrected(self), self.fvi.cands, self.noise, (self.phi0, 0.02),
                          _APEX_COLS)
        f.model_var = self.model_var
        f.reset(self.n)
        f.update(x, ~blind)
        f.m[blind, 3] = self.phi_hat[blind]
        f.P[blind, 3, 3] = _PHI_BLIND_SD ** 2 * SECTION_WEIGHTS[3] ** 2
        self.filter = f

    def _jtheta_at(self, x: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``J_theta`` (m, 4, 11) of the nearest rows at actions ``a``, linear between the two
        nearest candidates (as :meth:`~.beattable.BeatTable.predict_at`)."""
        c = np.asarray(self.fvi.cands, np.float64)
        _, j = self.table.tree.query(x / self.table.scale)
        k = np.clip(np.searchsorted(c, a) - 1, 0, c.size - 2)
        wt = np.clip((a - c[k]) / (c[k + 1] - c[k]), 0.0, 1.0)
        return (1 - wt)[:, None, None] * self.jtheta[j, k] + wt[:, None, None] * self.jtheta[j, k + 1]

    def _predict_phi(self, x: np.ndarray, a: np.ndarray) -> None:
        """``phi`` at the next decision as the tables predict it (the identification table
        under ``a = 0`` before the identification; after it, the beat table at ``a``, linear
        between the two nearest candidates, corrected by ``J_theta theta``)."""
        if self.k <= self.id_beats:
            nxt = self.ident.predict(x)[:, 3]
        else:
            pred, _, ok = _Corrected(self).predict_at(x, a, np.asarray(self.fvi.cands, np.float64))
            nxt = np.where(ok, pred[:, 3], np.nan)
        self.phi_hat = np.where(np.isfinite(nxt), nxt, self.phi0)


#: the filter's model error per beat of the height and of phi (r and rdot are taken as sensed,
#: as :data:`~.beattable._APEX_MODEL_VAR` does)
FILTER_SD = (1e-3, 1e-4)


def chaos_record(policy: Any, n: int, seed: int, beats: int, **env_options: Any
                 ) -> tuple[np.ndarray, np.ndarray]:
    """What the identification reads: the section states ``policy`` sees (its
    :meth:`AdaptiveTableLookahead.section_state`) over ``beats`` beats of the chaos under the
    nominal light (``a = 0``) of ``n`` envs of its problem with ``env_options`` (e.g.
    ``param_jitter``, ``obs_noise``), seeds ``seed ..``: an array (beats + 1, n, 4); and the
    plants' true parameters (n, 11), read for measurements only."""
    import gymnasium as gym

    from lce_jump_env.plant import plant_of

    ctrl = policy.batch(n)
    venv = gym.make_vec(policy.env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        **{**policy.env_kwargs, **env_options})
    try:
        obs, _ = venv.reset(seed=seed)
        true = plant_of(venv, "chaos_record").PB.copy()
        xs = [ctrl.section_state(obs)]
        for _ in range(beats):
            obs, *_ = venv.step(np.zeros((n, 1), np.float32))
            xs.append(ctrl.section_state(obs))
    finally:
        venv.close()
    return np.stack(xs), true


def filter_model_var(sd: Sequence[float]) -> np.ndarray:
    return np.array([float(sd[0]), 10.0, 10.0, float(sd[1])]) ** 2


class _Corrected:
    """The beat table's :meth:`~.beattable.BeatTable.predict_at` corrected by ``J_theta
    theta`` of a controller's rows (every row of the batch: the filter predicts all at once)."""

    def __init__(self, ctrl: "AdaptiveTableLookahead"):
        self.ctrl = ctrl

    def predict_at(self, x: np.ndarray, a: np.ndarray, cands: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.ctrl
        pred, J, ok = c.table.predict_at(x, a, cands)
        return pred + np.einsum("nij,nj->ni", c._jtheta_at(x, a), c.theta), J, ok


def load_adaptive(d: Any, mj: Any, model: dict[str, Any]
                  ) -> tuple[dict[str, Any], IdentTable, OrbitTable, np.ndarray]:
    """``(settings, ident, orbits, jtheta)`` of an :mod:`agents.adapt_table` model folder
    ``d`` (its ``model.json`` ``mj`` read as ``model``), every value and array checked (a
    :class:`~lce_jump_env.control.folder.ModelFolderError`)."""
    from .folder import (
        MAX_TABLE_BYTES,
        ModelFolderError,
        check_float,
        check_int,
        folder_file,
        read_npz,
    )

    ad = model.get("adaptive")
    if not isinstance(ad, dict):
        raise ModelFolderError(f"{mj}: no 'adaptive' block: not an agents.adapt_table model")
    settings = {
        "jitter": check_float(ad.get("jitter"), f"{mj}: adaptive.jitter", 0.0, 0.2,
                              open_low=True),
        "id_beats": check_int(ad.get("id_beats"), f"{mj}: adaptive.id_beats", 0, 10_000),
        "depth": check_int(ad.get("depth"), f"{mj}: adaptive.depth", 1, 2),
        "hold_q": check_float(ad.get("hold_q"), f"{mj}: adaptive.hold_q", 0.0, 1e6),
        "refine": check_float(ad.get("refine"), f"{mj}: adaptive.refine", 0.0, 1.0),
        "sensor_noise": None if ad.get("sensor_noise") is None else check_float(
            ad.get("sensor_noise"), f"{mj}: adaptive.sensor_noise", 0.0, 1.0),
        # a folder without them (built before the nominal gate): the gate off
        "nominal_rms": check_float(ad.get("nominal_rms", 0.0), f"{mj}: adaptive.nominal_rms",
                                   0.0, 1e3),
        "nominal_noise": None if ad.get("nominal_noise") is None else check_float(
            ad.get("nominal_noise"), f"{mj}: adaptive.nominal_noise", 0.0, 1.0)}
    fsd = ad.get("filter_sd", list(FILTER_SD))
    if not isinstance(fsd, list) or len(fsd) != 2:
        raise ModelFolderError(f"{mj}: adaptive.filter_sd must be 2 numbers (the model's error "
                               f"per beat of the height and of phi)")
    settings["filter_sd"] = [check_float(v, f"{mj}: adaptive.filter_sd", 0.0, 10.0,
                                         open_low=True) for v in fsd]
    arrays = {}
    for key, names in (("jtheta", ("Jtheta",)), ("ident", ("X", "F", "Jx", "Jt", "ok")),
                       ("orbits", ("theta", "x", "A", "B", "M"))):
        p = folder_file(d, ad.get(key), f"{mj}: adaptive.{key}")
        a = read_npz(p, str(p), MAX_TABLE_BYTES, names)
        for k in names:
            if k != "ok" and (a[k].dtype.kind != "f" or not np.isfinite(a[k]).all()):
                raise ModelFolderError(f"{p}: {k} must be finite floating-point numbers")
        arrays[key] = a
    try:
        ident = IdentTable(**{k: arrays["ident"][k] for k in ("X", "F", "Jx", "Jt", "ok")})
        o = arrays["orbits"]
        orbits = OrbitTable(o["theta"], o["x"], o["A"], o["B"], o["M"])
    except ValueError as e:
        raise ModelFolderError(f"{d}: {e}") from None
    return settings, ident, orbits, _f16(arrays["jtheta"]["Jtheta"])


def describe(settings: dict[str, Any], ident: IdentTable, orbits: OrbitTable,
             table: BeatTable) -> str:
    """The one-paragraph description of an adaptive table policy."""
    s = settings
    return (f"the nominal light for {s['id_beats']} apexes, then the plant's parameter offsets "
            f"by least squares through a table of the chaos' beats with their parameter "
            f"sensitivities ({len(ident)} states, prior +-{s['jitter']:g}), its orbit from a "
            f"table of {len(orbits)} orbits of the family, and fvi's "
            f"{'two-beat ' if s['depth'] == 2 else ''}lookahead ({table.n_candidates} actions) "
            f"through a table of the beat ({len(table)} states) corrected by J_theta theta, "
            f"aimed at the identified orbit; the section LQR of that orbit where the sensed "
            f"q < {s['hold_q']:g}" + (
                f"; where the nominal model already explains those apexes (median one-beat "
                f"error below {s['nominal_rms']:g}, scaled), the nominal table policy"
                + ("" if s.get("nominal_noise") is None else
                   f" with its filter of sensor noise {s['nominal_noise']:g}")
                if s.get("nominal_rms", 0.0) > 0 else ""))
