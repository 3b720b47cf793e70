"""A tabulated local-linear model of the one-beat map, and the policy that looks ahead through it
(what :mod:`agents.tabulate` builds): fitted value iteration's lookahead without the simulator.

:class:`~lce_jump_env.control.lookahead.FVIController` reaches period 1 from the chaos by simulating each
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

With a sensor model (``sensor_noise``, the observation noise in observation scales that the
policy assumes), :class:`SectionFilter` estimates the section state from the observations and
the table's own prediction of the beat (an extended Kalman filter): ``r`` and ``phi`` are
predicted to about 1e-7 (their error is far below the noise even where the beat's ``y`` is not
predicted: contact makes that part of the map rough), so the estimate takes ``y`` and ``ydot`` as
sensed (model variance ``_Y_VAR``) and filters ``r`` and ``phi``; a ``phi`` that is not observed
(it reads exactly its scaled centre) is the model's prediction, corrected through its coupling
to the sensed ``r``.

On the apex section (an fvi model of ``decision="apex"``: the state ``(y, r, rdot, phi)``,
``ydot = 0``) the rows and the policy use those columns, and the policy reads the height from the
observation's newest apex height (the apex it stands at, read by the height sensor with the
same noise as ``y``) instead of the sensed ``y``. Its filter takes ``r`` and ``rdot`` as sensed
and filters the height (the sensor's variance, and the table's prediction of the next apex to
about 3e-4) and ``phi`` (:data:`_APEX_MODEL_VAR`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lce_jump_env.plant import OBS_CENTER, OBS_SCALE, SECTION_COLUMNS, SECTION_IDX

__all__ = ["BeatTable", "TableLookahead", "SectionFilter", "table_rows", "save_rows",
           "best_candidate", "TABLE_FILE"]

TABLE_FILE = "table.npz"
_FIELDS = ("X", "F", "J", "ok")
_J_MAX = 6.0e4
#: the largest magnitude of a section state in a table (X, and F where the beat was simulated):
#: the shipped tables stay within 10, and no observable state lies beyond 30 (the clip of the
#: observation: OBS_CENTER +- OBS_CLIP * OBS_SCALE)
_F_BOUND = 100.0
#: the filter's model variances per beat of (y, ydot, r, phi): y and ydot are taken as sensed
#: (the table's y misses by 1e-3 - 1 on one beat in eight, where the contact makes the beat
#: rough), r and phi as predicted to 2e-6 (99.9 % of the table policy's own beats: < 2e-6)
_MODEL_VAR = np.array([10.0, 10.0, 2e-6, 2e-6]) ** 2
#: the variance of a sensor reading that carries no information (phi when not observed)
_BLIND_VAR = 1e6
#: the columns of the apex section (y, r, rdot, phi), and the observation column of the newest
#: apex height
_APEX_COLS = list(SECTION_COLUMNS["apex"][0])
_OBS_APEX = 6
#: the observation scale of the apex height (the filter's variance of the sensed apex record is
#: that of the env's sensor: ``(noise * _APEX_SCALE) ** 2``)
_APEX_SCALE = float(OBS_SCALE[_OBS_APEX])
#: the model variances on the apex section (y, r, rdot, phi): y and phi are filtered. The apex's
#: time comes from the bouncing, so r and rdot at the next apex are rough (filtering them too
#: cost 4 points at 1e-4 noise on 128 selection seeds); phi relaxes smoothly. The height's 3e-4:
#: at the honest 1e-3 noise on the apex record, 60 of 64 selection seeds (50000 ..) against 55
#: with y taken as sensed (McNemar 5 : 0; 1e-2: 56, 3e-3: 56, 1e-3: 57, 1e-4: 59, 3e-5: 59);
#: at 1e-4 noise 64 of 64 either way
_APEX_MODEL_VAR = np.array([3e-4, 10.0, 10.0, 2e-6]) ** 2


def table_rows(snap: dict[str, np.ndarray], config: Any, cands: np.ndarray, eps: float = 1e-5,
               rows: int = 256) -> dict[str, np.ndarray]:
    """The table rows of the states of a :meth:`~lce_jump_env.plant.BalloonBatch.snapshot` on
    the section of the env's decision (maxima of ``r``, or apexes): ``X`` (n, 4), the successors
    ``F`` (n, C, 4), their Jacobians ``J`` (n, C, 4, 4) by forward differences of step ``eps`` in
    each section coordinate, and ``ok`` (n, C), every one of the five beats simulated without a
    numerical failure."""
    from .lookahead import OneBeat

    beat = OneBeat(config, np.asarray(cands, np.float32), rows=rows)
    X = snap["S"][:, beat.cols].copy()
    F0, ok = beat(snap)
    J = np.empty(F0.shape + (4,))
    for k, col in enumerate(beat.cols):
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

    def predict_at(self, x: np.ndarray, a: np.ndarray, cands: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x', J, ok)``: the predicted successor (m, 4) of section states ``x`` (m, 4) under
        actions ``a`` (m,) anywhere in the range of the (sorted) candidate actions ``cands``
        (linear between the two nearest candidates, as are the Jacobians ``J`` (m, 4, 4)), and
        whether both beats were simulated."""
        x = np.asarray(x, np.float64).reshape(-1, 4)
        _, j = self.tree.query(x / self.scale)
        c = np.asarray(cands, np.float64)
        k = np.clip(np.searchsorted(c, a) - 1, 0, c.size - 2)
        w = np.clip((a - c[k]) / (c[k + 1] - c[k]), 0.0, 1.0)
        d = x - self.X[j]
        f0 = self.F[j, k] + (self.J[j, k] * d[:, None, :]).sum(-1)
        f1 = self.F[j, k + 1] + (self.J[j, k + 1] * d[:, None, :]).sum(-1)
        J = (1 - w)[:, None, None] * self.J[j, k] + w[:, None, None] * self.J[j, k + 1]
        return (1 - w)[:, None] * f0 + w[:, None] * f1, J, self.ok[j, k] & self.ok[j, k + 1]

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
    def load(cls, path: str | Path, n_candidates: int | None = None) -> "BeatTable":
        """The table of the file ``path`` (what :meth:`save` writes), read as untrusted data:
        at most :data:`~lce_jump_env.control.folder.MAX_TABLE_BYTES` inflated (checked
        before inflating), every array finite and of the table's shapes, ``n_candidates``
        (when given: those of the fvi model it serves) candidates, the successors of the
        simulated beats within :data:`_F_BOUND` of the states (a
        :class:`~lce_jump_env.control.folder.ModelFolderError` otherwise)."""
        from .folder import MAX_TABLE_BYTES, ModelFolderError, read_npz

        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"{p} is missing: build a table with python -m agents.tabulate")
        try:
            d = read_npz(p, str(p), MAX_TABLE_BYTES, (*_FIELDS, "scale"))
        except ModelFolderError as e:
            if "lacks the arrays" in str(e):
                raise ModelFolderError(f"{e}: not a table of agents.tabulate") from None
            raise
        X, F, J, ok, scale = (d[k] for k in (*_FIELDS, "scale"))
        for k, v in (("X", X), ("F", F), ("J", J), ("scale", scale)):
            if v.dtype.kind != "f" or not np.isfinite(v).all():
                raise ModelFolderError(f"{p}: {k} must be finite floating-point numbers (dtype "
                                       f"{v.dtype}); the file is damaged or edited")
        if ok.dtype != np.bool_:
            raise ModelFolderError(f"{p}: ok must be booleans, has dtype {ok.dtype}")
        n = len(X) if X.ndim == 2 else -1
        C = F.shape[1] if F.ndim == 3 else -1
        if n < 1 or X.shape[1:] != (4,) or F.shape != (n, C, 4) or J.shape != (n, C, 4, 4) \
                or ok.shape != (n, C):
            raise ModelFolderError(f"{p}: X {X.shape}, F {F.shape}, J {J.shape}, ok {ok.shape} "
                                   f"do not fit n >= 1 rows of C candidates: expected (n, 4), "
                                   f"(n, C, 4), (n, C, 4, 4), (n, C)")
        if n_candidates is not None and C != n_candidates:
            raise ModelFolderError(f"{p}: a table of {C} candidates, but its fvi model has "
                                   f"{n_candidates}")
        if np.abs(X).max() > _F_BOUND or np.abs(F[ok]).max(initial=0.0) > _F_BOUND:
            raise ModelFolderError(f"{p}: section states beyond +-{_F_BOUND:g} (X or the "
                                   f"successors F of simulated beats): not a table of this "
                                   f"balloon; the file is damaged or edited")
        try:
            return cls(X, F, J, ok, scale)
        except ValueError as e:
            raise ModelFolderError(f"{p}: {e}") from None

    @classmethod
    def concat(cls, parts: Sequence[dict[str, np.ndarray]], scale: np.ndarray) -> "BeatTable":
        return cls(*(np.concatenate([p[k] for p in parts]) for k in _FIELDS), scale)


def best_candidate(fvi: Any, Xn: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """``argmax_c r(x'_c) + gamma V(x'_c)`` over the successors ``Xn`` (m, C, 4) of the fvi
    controller ``fvi`` (a failed beat never wins)."""
    Q = fvi.rew(Xn) + fvi.gamma * fvi.value(Xn)
    Q[~ok] = -np.inf
    return np.argmax(Q, axis=1)


class SectionFilter:
    """An extended Kalman filter of the section state on a :class:`BeatTable`'s model of the
    beat, one estimate per row of a batch (see the module docstring).

    ``update(z, observed_phi, a_prev)`` takes the sensed section states ``z`` (m, 4), whether
    each row's ``phi`` was observed, and returns the estimates; ``record(a)`` keeps the actions
    taken from them for the next prediction. ``noise`` is the sensor noise in observation scales
    (``obs_noise`` of the env) the filter assumes; ``phi_prior`` the mean and standard deviation
    of an unobserved ``phi`` at an episode's start.
    """

    def __init__(self, table: BeatTable, cands: np.ndarray, noise: float,
                 phi_prior: tuple[float, float], cols: Sequence[int] = SECTION_IDX):
        from lce_jump_env.params import check_number

        self.table, self.cands = table, np.sort(np.asarray(cands, np.float64))
        self.noise = check_number("sensor_noise", noise, low=0)
        self.R = np.diag((max(self.noise, 1e-12) * OBS_SCALE[list(cols)]) ** 2)
        self.model_var = _MODEL_VAR
        if list(cols) == _APEX_COLS:  # the height read from the (sensed) apex record
            self.R[0, 0] = (max(self.noise, 1e-12) * _APEX_SCALE) ** 2
            self.model_var = _APEX_MODEL_VAR
        self.phi_prior = (float(phi_prior[0]), float(phi_prior[1]))
        self.reset(0)

    def reset(self, n: int) -> None:
        """Forget every estimate: ``n`` rows, each starting afresh at its next update."""
        self.m = np.zeros((n, 4))
        self.P = np.zeros((n, 4, 4))
        self.a = np.zeros(n)
        self.started = np.zeros(n, bool)

    def update(self, z: np.ndarray, observed_phi: np.ndarray) -> np.ndarray:
        """The estimates (m, 4) after the sensor readings ``z`` of every row."""
        z = np.asarray(z, np.float64)
        n = z.shape[0]
        if n != self.m.shape[0]:
            raise ValueError(f"SectionFilter: {n} readings for {self.m.shape[0]} rows")
        R = np.broadcast_to(self.R, (n, 4, 4)).copy()
        blind = ~np.asarray(observed_phi, bool)
        R[blind, 3, 3] = _BLIND_VAR
        z = z.copy()
        m, P = z.copy(), R.copy()
        # a fresh row: the reading, and the prior of an unobserved phi
        m[blind, 3] = self.phi_prior[0]
        P[blind, 3, 3] = self.phi_prior[1] ** 2
        i = np.flatnonzero(self.started)
        if i.size:
            pred, J, ok = self.table.predict_at(self.m[i], self.a[i], self.cands)
            ok &= np.isfinite(pred).all(1) & np.isfinite(J).all((1, 2))
            Pp = J @ self.P[i] @ J.transpose(0, 2, 1) + np.diag(self.model_var)
            zi = z[i]
            zi[blind[i], 3] = pred[blind[i], 3]  # no innovation where phi is not read
            S = Pp + R[i]
            gain = np.linalg.solve(S, Pp).transpose(0, 2, 1)  # Pp S^-1 (S, Pp symmetric)
            mi = pred + (gain @ (zi - pred)[:, :, None])[:, :, 0]
            Pi = Pp - gain @ Pp
            Pi = 0.5 * (Pi + Pi.transpose(0, 2, 1))
            good = ok & np.isfinite(mi).all(1)  # a beat the table cannot predict: start again
            m[i[good]], P[i[good]] = mi[good], Pi[good]
        self.m, self.P = m, P
        self.started[:] = True
        return m.copy()

    def record(self, a: np.ndarray) -> None:
        """The actions taken from the last estimates (held for the beat the next update sees)."""
        self.a = np.asarray(a, np.float64).reshape(-1).copy()


class TableLookahead:
    """The batch controller: one-step lookahead through a :class:`BeatTable` on the value of an
    fvi model, the section LQR where the estimated ``q < hold_q`` (for
    :func:`lce_jump_env.control.controllers.rollout` and :class:`lce_jump_env.control.policies.TablePolicy`). It
    reads the observation only (no ``attach``). With ``sensor_noise`` (not None) the section
    state is estimated by a :class:`SectionFilter` (then :meth:`reset` must start every
    episode); without, it is the sensed one."""

    def __init__(self, table: BeatTable, fvi: Any, hold_q: float = 1.0,
                 sensor_noise: float | None = None):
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
        #: the section's state columns (the fvi model's); at an apex y is the apex record
        self.cols = list(fvi.cols)
        self.apex = self.cols == _APEX_COLS
        self.filter = None
        if sensor_noise is not None:
            phi = table.X[:, 3]
            self.filter = SectionFilter(table, fvi.cands, sensor_noise,
                                        (float(phi.mean()), float(phi.std())), self.cols)

    def reset(self, seeds: Sequence[int]) -> None:
        if self.filter is not None:
            self.filter.reset(len(seeds))

    def section_state(self, obs: np.ndarray) -> np.ndarray:
        """The section state ``(y, ydot, r, phi)`` the observation shows (unscaled); at an apex
        ``(y, r, rdot, phi)`` with ``y`` the newest apex height."""
        o = np.asarray(obs)
        if o.ndim != 2 or o.shape[1] < (_OBS_APEX + 1 if self.apex else 5):
            raise ValueError(f"observations of shape (n, >= {_OBS_APEX + 1 if self.apex else 5}) "
                             f"expected, got {o.shape}")
        c = self.cols
        x = o[:, c].astype(np.float64) * OBS_SCALE[c] + OBS_CENTER[c]
        if self.apex:
            x[:, 0] = o[:, _OBS_APEX].astype(np.float64) * OBS_SCALE[_OBS_APEX] \
                + OBS_CENTER[_OBS_APEX]
        return x

    def estimate(self, obs: np.ndarray) -> np.ndarray:
        """The section state the controller acts on: sensed, or filtered (``sensor_noise``).
        A ``phi`` that reads exactly its scaled centre (0) counts as not observed."""
        x = self.section_state(obs)
        if self.filter is None:
            return x
        if self.filter.m.shape[0] != x.shape[0]:
            raise RuntimeError(f"TableLookahead: reset(seeds) for {x.shape[0]} envs must start "
                               f"the episodes (the filter keeps one estimate per env)")
        return self.filter.update(x, np.asarray(obs)[:, 4] != 0.0)

    def choice(self, x: np.ndarray) -> np.ndarray:
        """The index of the candidate the lookahead takes at section states ``x`` (m, 4) (the
        LQR's window aside)."""
        Xn, ok, _ = self.table.predict(x)
        return best_candidate(self.fvi, Xn, ok)

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        fv = self.fvi
        x = self.estimate(obs)
        a = fv.cands[self.choice(x)].astype(np.float64)
        if self.hold_q > 0:
            near = fv.rew.q(x) < self.hold_q
            if fv.K.ndim == 1:  # the period-1 section LQR (this arithmetic, to the last bit)
                lqr = np.clip(-((x - fv.rew.xs) * fv.K).sum(-1), -1.0, 1.0)
            else:
                lqr = fv.hold_law(x)
            a = np.where(near, lqr, a)
        if self.filter is not None:
            self.filter.record(a)
        return a[:, None]
