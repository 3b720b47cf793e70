"""Structured identification of a plant off the model: the parameter sensitivities of the
section map, a least-squares estimate of the parameter offsets from observed beats, and the
period-1 orbit of the identified plant.

A plant drawn with ``param_jitter`` has parameters ``p = p_nom * (1 + theta)`` (11 relative
offsets ``theta``, :data:`lce_jump_env.params.PARAM_NAMES`) and its own unstable period-1
orbit, 0.01-0.25 (scaled) from the nominal one; a controller that aims at the nominal orbit
fails. The pieces here estimate ``theta`` from what a controller sees (section states and
actions, over some tens of beats) and find the identified plant's orbit:

- :func:`beat`: one beat of the section map from a batch of snapshots, each row with its own
  state, action and parameters (one ``step`` of a :class:`~lce_jump_env.plant.BalloonBatch`);
- :func:`sensitivities`: the successor ``f(x, a; theta)`` and its Jacobians ``J_x``, ``J_a``,
  ``J_theta`` by central differences, every perturbed row in the same batched step;
- :func:`identify`: Gauss-Newton on the one-beat residuals ``x'_obs - f(x_obs, a; theta)``
  (scaled by the deviation weights, weighted by the sensor noise they carry through ``J_x``),
  a Gaussian prior of the jitter's size and the jitter's bounds (a bounded linear solve), and
  the SVD of the whitened sensitivities: which combinations of the parameters the data fix;
- :func:`fixed_point`: Newton on the section map of given parameters (the plant's own orbit),
  with its Jacobians ``A``, ``B`` for the section LQR;
- the planners built on them are in :mod:`.adaptive`.

Everything steps copies of the env's plant through :class:`~lce_jump_env.plant.BalloonBatch`
(snapshots with their ``P``/``PB`` rows replaced), never the kernels. ``python -m
lce_jump_env.control.adaptive`` with ``--report``, ``--planners`` or ``--orbits`` measures what
``docs/identification.md`` reports.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from lce_jump_env.params import PARAM_NAMES
from lce_jump_env.plant import OBS_SCALE, BalloonBatch, plant_of

from .lqr import dlqr
from .section import DEVIATION_WEIGHTS, section_layout

__all__ = ["beat", "with_params", "sensitivities", "Sensitivities", "identify",
           "Identification", "fixed_point", "FixedPoint", "scaled_distance", "record_beats",
           "Record", "N_PARAMS", "sensed_snapshot"]

N_PARAMS = len(PARAM_NAMES)
Snapshot = Mapping[str, np.ndarray]


def _weights(config: Any) -> np.ndarray:
    """The deviation scales of the section state of ``config``' decision mode."""
    cols, _ = section_layout(config.decision, "identification")
    return DEVIATION_WEIGHTS[cols]


def scaled_distance(x: np.ndarray, y: np.ndarray, config: Any) -> np.ndarray:
    """The Euclidean distance of section states ``x`` and ``y`` (..., 4) in the deviation
    scales of the section (:data:`~lce_jump_env.control.section.DEVIATION_WEIGHTS`)."""
    return np.linalg.norm((np.asarray(x) - np.asarray(y)) / _weights(config), axis=-1)


def with_params(snap: Snapshot, params: np.ndarray, rows: np.ndarray | None = None
                ) -> dict[str, np.ndarray]:
    """A copy of the snapshot's rows ``rows`` (all) whose parameters (current and episode's
    nominal ones, ``P`` and ``PB``) are ``params`` (one row of 11 per row, or one for all)."""
    idx = np.arange(len(snap["S"])) if rows is None else np.asarray(rows)
    out = {k: np.asarray(v)[idx].copy() for k, v in snap.items()}
    p = np.broadcast_to(np.asarray(params, np.float64), (idx.size, N_PARAMS))
    out["P"][:] = p
    out["PB"][:] = p
    return out


def beat(config: Any, snap: Snapshot, actions: np.ndarray, params: np.ndarray | None = None,
         X: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One beat of the section map from every row of a snapshot (one
    :meth:`~lce_jump_env.plant.BalloonBatch.step` of a batch of its rows).

    Parameters
    ----------
    config : lce_jump_env.plant.PlantConfig
        The plant's configuration (``plant.config``): the decision mode fixes the section.
    snap : mapping
        A :meth:`~lce_jump_env.plant.BalloonBatch.snapshot` of ``n`` rows on the section.
    actions : array (n,)
        The normalised action of each row (float64: used as given).
    params : array (n, 11) or (11,), optional
        Each row's parameters (default: the snapshot's own).
    X : array (n, 4), optional
        Each row's section state (default: the snapshot's); the coordinate the section fixes
        is set to 0.

    Returns
    -------
    (X', ok): the section states at the next decision (n, 4) and whether each row was
    simulated without a numerical failure.
    """
    cols, zero = section_layout(config.decision, "identification")
    s = with_params(snap, snap["P"] if params is None else params)
    if X is not None:
        s["S"][:, cols] = np.asarray(X, np.float64)
        s["S"][:, zero] = 0.0
    n = len(s["S"])
    sim = BalloonBatch(n, config)
    sim.restore(s, slice(None))
    sim.step(np.asarray(actions, np.float64).reshape(n, -1))
    ok = sim.ok.copy()
    Xn = sim.section_state(cols=cols)
    return Xn, ok & np.isfinite(Xn).all(1)


@dataclass
class Sensitivities:
    """The successor ``f`` (n, 4) of ``n`` section states and its Jacobians ``Jx`` (n, 4, 4)
    (``d f / d x``), ``Ja`` (n, 4) (``d f / d a``), ``Jtheta`` (n, 4, 11) (``d f / d theta``,
    ``theta`` the relative offsets of the parameters); ``ok``: every beat of the row ran."""

    f: np.ndarray
    Jx: np.ndarray
    Ja: np.ndarray
    Jtheta: np.ndarray
    ok: np.ndarray

    def predict(self, dx: np.ndarray | None = None, da: np.ndarray | None = None,
                dtheta: np.ndarray | None = None) -> np.ndarray:
        """The first-order successor ``f + J_x dx + J_a da + J_theta dtheta``."""
        out = self.f.copy()
        if dx is not None:
            out += np.einsum("nij,nj->ni", self.Jx, np.broadcast_to(dx, self.f.shape))
        if da is not None:
            out += self.Ja * np.asarray(da, float).reshape(-1, 1)
        if dtheta is not None:
            th = np.broadcast_to(np.asarray(dtheta, float), (len(self.f), N_PARAMS))
            out += np.einsum("nij,nj->ni", self.Jtheta, th)
        return out


def sensitivities(config: Any, snap: Snapshot, actions: np.ndarray, nominal: np.ndarray,
                  theta: np.ndarray | None = None, X: np.ndarray | None = None, *,
                  eps_x: float = 1e-6, eps_a: float = 1e-4, eps_theta: float = 1e-4,
                  jx: bool = True, ja: bool = True) -> Sensitivities:
    """The successor and its Jacobians by central differences, all in one batched step.

    The parameters of row ``i`` are ``nominal[i] * (1 + theta[i])`` (``theta`` (n, 11) or
    (11,), default 0); ``J_theta`` is the derivative in ``theta`` (at ``theta = 0``: ``d f /
    d log p``), ``J_x`` in the section state (``X``, default the snapshot's), ``J_a`` in the
    action. ``jx=False`` / ``ja=False`` skip those columns (their Jacobians are then 0).
    """
    S0 = np.asarray(snap["S"])
    n = len(S0)
    cols, _ = section_layout(config.decision, "identification")
    X0 = S0[:, cols].copy() if X is None else np.asarray(X, np.float64).reshape(n, 4)
    th0 = np.broadcast_to(np.zeros(N_PARAMS) if theta is None else np.asarray(theta, float),
                          (n, N_PARAMS))
    nom = np.broadcast_to(np.asarray(nominal, float), (n, N_PARAMS))
    a0 = np.asarray(actions, float).reshape(n)
    # the perturbations, in order: none, then +-eps of each chosen coordinate
    pert: list[tuple[str, int, float]] = [("", 0, 0.0)]
    for kind, m, e, on in (("x", 4, eps_x, jx), ("a", 1, eps_a, ja),
                           ("t", N_PARAMS, eps_theta, True)):
        if on:
            pert += [(kind, j, sgn * e) for j in range(m) for sgn in (1.0, -1.0)]
    P = len(pert)
    Xs = np.repeat(X0[None], P, 0)
    As = np.repeat(a0[None], P, 0)
    Ts = np.repeat(th0[None], P, 0).copy()
    for k, (kind, j, e) in enumerate(pert):
        if kind == "x":
            Xs[k, :, j] += e
        elif kind == "a":
            As[k] += e
        elif kind == "t":
            Ts[k, :, j] += e
    rows = np.tile(np.arange(n), P)
    big = {key: np.asarray(v)[rows] for key, v in snap.items()}
    params = np.tile(nom, (P, 1)) * (1.0 + Ts.reshape(-1, N_PARAMS))
    F, ok = beat(config, big, As.reshape(-1), params, Xs.reshape(-1, 4))
    F, ok = F.reshape(P, n, 4), ok.reshape(P, n).all(0)
    Jx, Ja, Jt = np.zeros((n, 4, 4)), np.zeros((n, 4)), np.zeros((n, 4, N_PARAMS))
    for k in range(1, P, 2):
        kind, j, e = pert[k]
        d = (F[k] - F[k + 1]) / (2 * e)
        if kind == "x":
            Jx[:, :, j] = d
        elif kind == "a":
            Ja[:] = d
        else:
            Jt[:, :, j] = d
    return Sensitivities(f=F[0], Jx=Jx, Ja=Ja, Jtheta=Jt, ok=ok)


# ----------------------------------------------------------------------------------------------
# records of observed beats
# ----------------------------------------------------------------------------------------------
@dataclass
class Record:
    """What a controller saw over ``N`` beats of ``G`` plants: ``snap`` the sensed snapshots
    at the decisions (rows ``g * N + k``: plant ``g``, beat ``k``; the nominal parameters, the
    section state as sensed), ``actions`` (G * N,) the action taken there, ``X_next``
    (G * N, 4) the sensed section state at the next decision, ``group`` (G * N,) the plant of
    each row; ``true_params`` (G, 11) the plants' parameters (for measurements only) and
    ``noise`` the sensor noise (observation scales) of the env."""

    snap: dict[str, np.ndarray]
    actions: np.ndarray
    X_next: np.ndarray
    group: np.ndarray
    true_params: np.ndarray
    noise: float

    def first(self, n: int) -> "Record":
        """The record of the first ``n`` beats of every plant."""
        N = int(np.bincount(self.group).max())
        keep = (np.arange(len(self.group)) % N) < n
        return Record({k: v[keep] for k, v in self.snap.items()}, self.actions[keep],
                      self.X_next[keep], self.group[keep], self.true_params, self.noise)


def sensed_snapshot(plant: BalloonBatch) -> dict[str, np.ndarray]:
    """A planner's snapshot of ``plant`` on its section: the state as sensed and the nominal
    parameters; at an apex the height is the apex just recorded (exact: the sensor's noise is
    on the state, not on the apex record) and ``ydot = 0``."""
    snap = plant.snapshot(sensed=True)
    cols, zero = section_layout(plant.config.decision, "identification")
    if plant.config.decision == "apex":
        snap["S"][:, 0] = plant.recent_apexes(1)[:, 0]
    snap["S"][:, zero] = 0.0
    return snap


def record_beats(env_id: str, seed: int, n_plants: int, n_beats: int,
                 env_kwargs: Mapping[str, Any] | None = None, explore: float = 0.0,
                 action_seed: int = 0) -> Record:
    """Run ``n_plants`` envs (seeds ``seed..``) for ``n_beats`` decisions under random actions
    ``U(-explore, explore)`` (0: the nominal light) and record what a controller sees."""
    import gymnasium as gym

    venv = gym.make_vec(env_id, num_envs=n_plants, vectorization_mode="vector_entry_point",
                        **dict(env_kwargs or {}))
    try:
        venv.reset(seed=seed)
        plant = plant_of(venv, "record_beats")
        cols, _ = section_layout(plant.config.decision, "record_beats")
        rng = np.random.default_rng([action_seed, 7])
        true = plant.PB.copy()
        snaps, acts = [], []
        for _ in range(n_beats + 1):
            snaps.append(sensed_snapshot(plant))
            a = rng.uniform(-explore, explore, n_plants) if explore > 0 else np.zeros(n_plants)
            a = a.astype(np.float32)
            acts.append(a.astype(np.float64))
            venv.step(a[:, None])
        G, N = n_plants, n_beats
        order = np.arange(G * N)
        g, k = order // N, order % N
        snap = {key: np.stack([snaps[kk][key][gg] for gg, kk in zip(g, k)])
                for key in snaps[0]}
        Xn = np.stack([snaps[kk + 1]["S"][gg, cols] for gg, kk in zip(g, k)])
        A = np.array([acts[kk][gg] for gg, kk in zip(g, k)])
        return Record(snap, A, Xn, g, true, float(plant.config.sensor.obs_noise))
    finally:
        venv.close()


# ----------------------------------------------------------------------------------------------
# identification
# ----------------------------------------------------------------------------------------------
@dataclass
class Identification:
    """The estimate of one plant: ``theta`` (11,) the relative parameter offsets, ``cov`` their
    posterior covariance (11, 11), ``singular_values`` and ``directions`` (rows of ``V^T``) of
    the whitened sensitivities in units of the prior (a singular value above 1: the data fix
    that combination better than the prior does), ``rms_nominal`` and ``rms_fit`` the RMS
    scaled one-beat residual under the starting (``theta0``: by default the nominal) and the
    identified parameters, ``n_used`` the
    beats kept (an outlier beat is dropped) and ``iterations``."""

    theta: np.ndarray
    cov: np.ndarray
    singular_values: np.ndarray
    directions: np.ndarray
    rms_nominal: float
    rms_fit: float
    n_used: int
    iterations: int

    @property
    def n_identified(self) -> int:
        """How many combinations the data fix better than the prior (singular value > 1)."""
        return int((self.singular_values > 1.0).sum())


def identify(config: Any, record: Record, jitter: float, *, noise: float | None = None,
             model_std: float = 1e-6, iters: int = 6, outlier: float = 8.0,
             nominal: np.ndarray | None = None, theta0: np.ndarray | None = None
             ) -> list[Identification]:
    """Estimate each plant's parameter offsets from its observed beats (see the module
    docstring): Gauss-Newton on the scaled one-beat residuals with ``J_theta``, a Gaussian
    prior ``theta_i ~ N(0, jitter^2 / 3)`` (the variance of the env's uniform draw) and the
    bounds ``|theta_i| <= jitter`` (a bounded linear least-squares solve per step).

    ``noise`` (default the record's) is the sensor noise in observation scales the weighting
    assumes: the residual of beat ``k`` carries ``n_(k+1) - J_x n_k``, so each residual is
    whitened by ``R + J_x R J_x^T + model_std^2`` (scaled units). A beat whose whitened residual
    exceeds ``outlier`` times the median (a beat the linear model cannot follow: an event that
    comes or goes) is dropped at each step. ``theta0`` (G, 11) starts the iteration (default
    0, the nominal model).
    """
    from scipy.optimize import lsq_linear

    noise = record.noise if noise is None else float(noise)
    w = _weights(config)
    cols, _ = section_layout(config.decision, "identification")
    nom = config.plant.params.as_array() if nominal is None else np.asarray(nominal, float)
    snap, U, Y, grp = record.snap, record.actions, record.X_next, record.group
    G = int(grp.max()) + 1
    R = np.diag(((noise * OBS_SCALE[cols]) / w) ** 2)  # the sensor's variance, scaled units
    if config.decision == "apex":
        R[0, 0] = 0.0  # the height is the apex record
    prior_sd = jitter / np.sqrt(3.0)
    theta = np.zeros((G, N_PARAMS)) if theta0 is None else np.array(theta0, float).reshape(G, -1)
    keep = np.ones(len(U), bool)
    L = None
    out_rms0 = np.zeros(G)
    it_done = 0
    for it in range(iters):
        sens = sensitivities(config, snap, U, nom, theta[grp], jx=(noise > 0 and it == 0),
                             ja=False)
        r = (Y - sens.f) / w  # scaled residuals
        Jt = sens.Jtheta / w[:, None]
        if L is None:  # the whitening of each residual (fixed after the first step)
            C = np.broadcast_to(R + model_std ** 2 * np.eye(4), (len(U), 4, 4)).copy()
            if noise > 0:
                Jxs = sens.Jx / w[:, None] * w[None, :]
                C += Jxs @ R @ Jxs.transpose(0, 2, 1)
            L = np.linalg.cholesky(np.linalg.inv(C)).transpose(0, 2, 1)  # L C L^T = I
            out_rms0 = np.array([np.sqrt(np.mean(r[grp == g] ** 2)) for g in range(G)])
        rw = np.einsum("nij,nj->ni", L, r)
        Jw = np.einsum("nij,njk->nik", L, Jt)
        good = sens.ok & np.isfinite(rw).all(1) & np.isfinite(Jw).all((1, 2))
        e = np.linalg.norm(rw, axis=1)
        new = theta.copy()
        for g in range(G):
            m = (grp == g) & good
            med = np.median(e[m]) if m.any() else 0.0
            m &= e <= outlier * max(med, 1e-12)
            keep[grp == g] = m[grp == g]
            A = np.vstack([Jw[m].reshape(-1, N_PARAMS) * prior_sd,
                           np.eye(N_PARAMS)])
            # in z = theta / prior_sd: |rw + Jw theta_cur - Jw prior_sd z|^2 + |z|^2
            b = np.concatenate([(rw[m] + np.einsum("nij,j->ni", Jw[m], theta[g])).ravel(),
                                np.zeros(N_PARAMS)])
            bound = jitter / prior_sd
            sol = lsq_linear(A, b, bounds=(-bound, bound), method="bvls")
            new[g] = sol.x * prior_sd
        it_done = it + 1
        step = np.abs(new - theta).max()
        theta = new
        if step < 1e-7:
            break
    # the final residuals and the posterior at the estimate
    sens = sensitivities(config, snap, U, nom, theta[grp], jx=False, ja=False)
    r = (Y - sens.f) / w
    rw = np.einsum("nij,nj->ni", L, r)
    Jw = np.einsum("nij,njk->nik", L, sens.Jtheta / w[:, None])
    out = []
    for g in range(G):
        m = (grp == g) & keep & sens.ok
        A = Jw[m].reshape(-1, N_PARAMS) * prior_sd
        _, sv, Vt = np.linalg.svd(A, full_matrices=False)
        H = A.T @ A + np.eye(N_PARAMS)
        cov = np.linalg.inv(H) * prior_sd ** 2
        out.append(Identification(theta=theta[g].copy(), cov=cov, singular_values=sv,
                                  directions=Vt, rms_nominal=float(out_rms0[g]),
                                  rms_fit=float(np.sqrt(np.mean(r[m] ** 2))),
                                  n_used=int(m.sum()), iterations=it_done))
    return out


# ----------------------------------------------------------------------------------------------
# the plant's own period-1 orbit
# ----------------------------------------------------------------------------------------------
@dataclass
class FixedPoint:
    """Period-1 fixed points ``x`` (G, 4) of the section map of ``G`` parameter sets at the
    action ``action``, the Jacobians ``A`` (G, 4, 4) and ``B`` (G, 4) there, and the Newton
    residual (G,) (``inf`` where a beat failed)."""

    x: np.ndarray
    A: np.ndarray
    B: np.ndarray
    residual: np.ndarray
    action: float

    def lqr_gain(self, q: float = 1.0, r: float = 1e-4) -> np.ndarray:
        """The section LQR gains (G, 4) for ``Q = q I``, ``R = r`` (as :func:`section_model`)."""
        return np.stack([dlqr(A, B[:, None], q * np.eye(4), np.array([[r]]))[0].ravel()
                         for A, B in zip(self.A, self.B)])


def fixed_point(config: Any, template: Snapshot, params: np.ndarray, x0: np.ndarray,
                action: float = 0.0, eps: float = 1e-7, iters: int = 25,
                tol: float = 1e-11) -> FixedPoint:
    """Newton on the section map ``x' = F(x, action)`` of each of ``G`` parameter sets
    ``params`` (G, 11), from ``x0`` (G, 4) or (4,), on copies of ``template`` (a snapshot
    on the section: one row for all, or one per set; its modes, step proposal and the like).
    Central differences of step ``eps``; the final Jacobians at the fixed point."""
    params = np.atleast_2d(np.asarray(params, float))
    G = len(params)
    rows = np.zeros(G, np.int64) if len(template["S"]) == 1 else np.arange(G)
    tpl = {k: np.asarray(v)[rows] for k, v in template.items()}
    x = np.broadcast_to(np.asarray(x0, float), (G, 4)).copy()
    U = np.full(G, float(action))
    res = np.full(G, np.inf)
    done = np.zeros(G, bool)
    A = np.zeros((G, 4, 4))
    for _ in range(iters):
        s = _jac_x(config, tpl, U, params, x, eps)
        d = s.f - x
        res = np.where(s.ok, np.abs(d).max(1), np.inf)
        A = s.Jx
        done = res < tol
        if done.all():
            break
        M = A - np.eye(4)
        # a failed beat or a singular Newton matrix: that row stops where it is (its residual
        # stays above tol)
        stuck = ~s.ok | ~np.isfinite(M).all((1, 2)) | ~np.isfinite(d).all(1)
        stuck |= np.abs(np.linalg.det(np.where(stuck[:, None, None], -np.eye(4), M))) < 1e-12
        M[stuck] = -np.eye(4)
        step = np.linalg.solve(M, np.where(stuck[:, None], 0.0, d)[:, :, None])[:, :, 0]
        x = np.where(done[:, None] | stuck[:, None], x, x - step)
    B = _jac_a(config, tpl, U, params, x)
    return FixedPoint(x=x, A=A, B=B, residual=res, action=float(action))


def _jac_x(config: Any, snap: Snapshot, U: np.ndarray, params: np.ndarray, X: np.ndarray,
           eps: float) -> Sensitivities:
    """``f`` and ``J_x`` only (central differences of step ``eps``), in one batched step."""
    n = len(X)
    Xs = np.repeat(X[None], 9, 0)
    for j in range(4):
        Xs[1 + 2 * j, :, j] += eps
        Xs[2 + 2 * j, :, j] -= eps
    rows = np.tile(np.arange(n), 9)
    big = {k: np.asarray(v)[rows] for k, v in snap.items()}
    F, ok = beat(config, big, np.tile(U, 9), np.tile(params, (9, 1)), Xs.reshape(-1, 4))
    F, ok = F.reshape(9, n, 4), ok.reshape(9, n).all(0)
    Jx = np.stack([(F[1 + 2 * j] - F[2 + 2 * j]) / (2 * eps) for j in range(4)], axis=-1)
    return Sensitivities(f=F[0], Jx=Jx, Ja=np.zeros((n, 4)), Jtheta=np.zeros((n, 4, 0)), ok=ok)


def _jac_a(config: Any, snap: Snapshot, U: np.ndarray, params: np.ndarray, X: np.ndarray,
           eps: float = 1e-4) -> np.ndarray:
    """``J_a`` (n, 4) by central differences of step ``eps``, in one batched step."""
    n = len(X)
    rows = np.tile(np.arange(n), 2)
    big = {k: np.asarray(v)[rows] for k, v in snap.items()}
    F, _ = beat(config, big, np.concatenate([U + eps, U - eps]), np.tile(params, (2, 1)),
                np.tile(X, (2, 1)))
    return (F[:n] - F[n:]) / (2 * eps)
