"""The section map of a one-decision-per-cycle (or per-apex) env at a period-1 orbit: its fixed
point, its Jacobians and the LQR gain (the model behind ``lce_jump_env.control.controllers.SectionOGY`` and
the reward of :mod:`agents.fvi`).

Two sections: at a maximum of ``r`` (``decision="cycle"``, the state ``(y, ydot, r, phi)``,
``rdot = 0``) and at an apex of a jump (``decision="apex"``, the state ``(y, r, rdot, phi)``,
``ydot = 0``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lce_jump_env.envs.tasks import ORBIT_2505
from lce_jump_env.plant import SECTION_COLUMNS, plant_of, section_columns

from .lqr import dlqr

__all__ = ["SectionModel", "section_model", "PeriodicOrbit", "periodic_orbit", "SECTION_COLUMNS",
           "DEVIATION_WEIGHTS", "section_layout", "full_states"]

#: the scale of a deviation in each state column ``(y, ydot, r, rdot, phi)`` from an orbit (the
#: start noise's, ``rdot`` as ``r``): at a maximum of ``r`` the section weights (1, 1, 0.3, 0.15)
DEVIATION_WEIGHTS = np.array([1.0, 1.0, 0.3, 0.3, 0.15])


def section_layout(decision: str, who: str = "a section model") -> tuple[list[int], int]:
    """``(cols, zero)`` of a decision mode: the state columns of its section state and the one
    the section fixes at 0 (``rdot`` at a maximum of ``r``, ``ydot`` at an apex)."""
    cols = section_columns(decision, who)  # the ValueError that names the modes
    return cols, int(SECTION_COLUMNS[decision][1])


def full_states(X: np.ndarray, decision: str = "cycle") -> np.ndarray:
    """The states ``(y, ydot, r, rdot, phi)`` (n, 5) of section states ``X`` (n, 4) of a
    decision mode: the fixed coordinate 0, ``y`` at least 0 (for ``reset(options={"state"})``)."""
    cols, zero = section_layout(decision)
    X = np.asarray(X, float).reshape(-1, 4)
    S = np.zeros((len(X), 5))
    S[:, cols] = X
    S[:, zero] = 0.0
    S[:, 0] = np.maximum(S[:, 0], 0.0)
    return S


@dataclass
class SectionModel:
    """Fixed point ``x*`` of the section map ``x' = F(x, u)`` at ``u = 0`` (``x = (y, ydot, r,
    phi)`` at a maximum of ``r``, or ``(y, r, rdot, phi)`` at an apex: the columns ``cols`` of
    the state), its Jacobians ``A``, ``B`` and the LQR gain ``K``."""

    x_star: np.ndarray
    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    residual: float
    cols: tuple[int, ...] = SECTION_COLUMNS["cycle"][0]


def _section_map(src, row: int, cols: list[int], zero: int, who: str):
    """``F(X, U)``: one beat of the section map from section states ``X`` (m, 4) under the
    actions ``U`` (m,), on a serial clone of row ``row`` of the plant ``src`` (its other state
    as at the section; the coordinate ``zero`` that the section fixes at 0)."""
    base = src.snapshot([row])
    sim = src.clone([row], 6, parallel=False)

    def F(X: np.ndarray, U: np.ndarray) -> np.ndarray:
        m = len(X)
        sim.restore(base, slice(0, m), np.zeros(m, dtype=np.int64))
        S = sim.states()
        S[:m, cols] = X
        S[:m, zero] = 0.0
        sim.set_state(S)
        sim.step(np.asarray(U).astype(np.float32), slice(0, m))
        if not sim.ok[:m].all():  # a failed row keeps its state: a false fixed point
            raise ValueError(f"{who}: the section map could not be simulated from "
                             f"{X[0].tolist()} (a numerical failure; not a physical state?)")
        return sim.states()[:m][:, cols].copy()  # C order: the same LQR to the last bit

    return F


def section_model(env_id: str = "LCEBalloonJumpCycle-v0", x0=None, q: float = 1.0,
                  r: float = 1e-4, eps: float = 1e-6,
                  env_kwargs: dict | None = None) -> SectionModel:
    """Newton on the exact section map of a one-decision-per-cycle or per-apex env (copies of
    its batch, finite differences), then the discrete LQR gain for ``Q = q I``, ``R = r``.
    Without ``x0`` the orbit is the h = 2.505 one (:data:`ORBIT_2505`)."""
    import gymnasium as gym

    venv = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point",
                        **(env_kwargs or {}))
    src = plant_of(venv, "section_model")
    decision = src.config.decision
    if decision not in SECTION_COLUMNS:
        venv.close()
        raise ValueError(f"{env_id}: the section model needs decision='cycle' (one decision per "
                         f"maximum of r) or decision='apex' (one per apex), not {decision!r}")
    cols, zero = SECTION_COLUMNS[decision]
    cols_l = list(cols)
    if x0 is None:  # the orbit's state at a maximum of r; the env advances it to its section
        venv.reset(seed=0, options={"state": list(ORBIT_2505), "warmup": 0.0})
        # on the r-max section the start itself (as it always was: Newton's result is the same
        # to the last bit, and chaotic runs of the LQR repeat exactly)
        x = (np.array(ORBIT_2505)[cols_l] if decision == "cycle"
             else src.states()[0][cols_l].copy())
    else:
        x = np.asarray(x0, float).copy()
        if x.shape != (4,):
            venv.close()
            raise ValueError(f"x0 must be a section state of 4 numbers, got shape {x.shape}")
        s0 = np.zeros(5)
        s0[cols_l] = x
        venv.reset(seed=0, options={"state": s0.tolist(), "warmup": 0.0})
    F = _section_map(src, 0, cols_l, zero, "section_model")

    res = np.inf
    for _ in range(20):
        X = np.vstack([x] + [x + eps * np.eye(4)[i] for i in range(4)])
        FX = F(X, np.zeros(5))
        A = ((FX[1:] - FX[0]) / eps).T
        res = float(np.abs(FX[0] - x).max())
        if res < 1e-11:
            break
        x = x - np.linalg.solve(A - np.eye(4), FX[0] - x)
    FU = F(np.vstack([x, x]), np.array([0.0, 1e-3]))
    B = ((FU[1] - FU[0]) / 1e-3)[:, None]
    Kg, _ = dlqr(A, B, q * np.eye(4), np.array([[r]]))
    venv.close()
    return SectionModel(x_star=x, A=A, B=B, K=Kg.ravel(), residual=res, cols=tuple(cols))


@dataclass
class PeriodicOrbit:
    """A period-``k`` orbit of the r-max section map under a constant action: its ``k`` section
    states ``points`` (k, 4) (``points[i + 1] = F(points[i], action)``), the Jacobians ``A``
    (k, 4, 4) of the map at each, the Newton residual of ``F^k`` and the multipliers (the
    eigenvalues of ``A[k-1] ... A[0]``)."""

    points: np.ndarray
    A: np.ndarray
    action: float
    residual: float
    multipliers: np.ndarray


def periodic_orbit(env_id: str = "LCEBalloonJumpCycle-v0", period: int = 2, action: float = -0.8,
                   env_kwargs: dict | None = None, x0=None, seed: int = 0, n: int = 64,
                   eps: float = 1e-6) -> PeriodicOrbit:
    """Newton on ``F^period`` of the r-max section map at the constant ``action`` (copies of the
    env's batch, finite differences). Without ``x0`` the start is found by running the constant
    from ``n`` seeded starts (``seed``..) for most of an episode and taking the row whose section
    state repeats best after ``period`` beats and not after fewer (the attractor most of the
    basins lead to fastest). ``ValueError`` if no row settles on such an orbit."""
    import gymnasium as gym

    from lce_jump_env.params import check_number

    k = check_number("period", period, integer=True, low=1)
    u = check_number("action", action, low=-1.0, high=1.0)
    cols, zero = SECTION_COLUMNS["cycle"]
    cols_l = list(cols)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        **(env_kwargs or {}))
    src = plant_of(venv, "periodic_orbit")
    try:
        if src.config.decision != "cycle":
            raise ValueError(f"{env_id}: periodic_orbit needs decision='cycle'")
        venv.reset(seed=seed)
        if x0 is None:
            steps = int(gym.spec(env_id).max_episode_steps) - 2
            X = []
            for _ in range(steps):
                venv.step(np.full((n, 1), u, np.float32))
                X.append(src.states()[:, cols_l].copy())
            X = np.array(X)
            rep = np.abs(X[-1] - X[-1 - k]).max(1)
            shorter = np.min([np.abs(X[-1] - X[-1 - j]).max(1) for j in range(1, k)], axis=0) \
                if k > 1 else np.full(n, np.inf)
            cand = np.flatnonzero((rep < 1e-3) & (shorter > 1e-2))
            if not cand.size:
                raise ValueError(f"periodic_orbit: none of {n} runs at a = {u:g} settles on a "
                                 f"period-{k} orbit; pass x0")
            row = int(cand[np.argmin(rep[cand])])
            x = X[-1, row].copy()
        else:
            row = 0
            x = np.asarray(x0, float).copy()
            if x.shape != (4,):
                raise ValueError(f"x0 must be a section state of 4 numbers, got shape {x.shape}")
        step = _section_map(src, row, cols_l, zero, "periodic_orbit")

        def F(Xs: np.ndarray) -> np.ndarray:
            return step(Xs, np.full(len(Xs), u))

        def jac(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            FX = F(np.vstack([x] + [x + eps * np.eye(4)[i] for i in range(4)]))
            return FX[0], ((FX[1:] - FX[0]) / eps).T

        res = np.inf
        for _ in range(30):
            pts, Js, y = [], [], x
            for _ in range(k):
                pts.append(y)
                y, J = jac(y)
                Js.append(J)
            M = np.eye(4)
            for J in Js:
                M = J @ M
            res = float(np.abs(y - x).max())
            if res < 1e-11:
                break
            x = x - np.linalg.solve(M - np.eye(4), y - x)
        if not res < 1e-8:
            raise ValueError(f"periodic_orbit: Newton did not converge (residual {res:.1e})")
        return PeriodicOrbit(points=np.array(pts), A=np.array(Js), action=u, residual=res,
                             multipliers=np.linalg.eigvals(M))
    finally:
        venv.close()
