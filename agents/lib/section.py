"""The section map of a one-decision-per-cycle env at a period-1 orbit: its fixed point, its
Jacobians and the LQR gain (the model behind ``agents.lib.controllers.SectionOGY`` and the reward of
:mod:`agents.fvi`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lce_jump_env.plant import plant_of
from lce_jump_env.envs.tasks import ORBIT_2505

from .lqr import dlqr

__all__ = ["SectionModel", "section_model"]


@dataclass
class SectionModel:
    """Fixed point ``x*`` of the section map ``x' = F(x, u)`` at ``u = 0`` (``x = (y, ydot, r,
    phi)`` at a maximum of ``r``), its Jacobians ``A``, ``B`` and the LQR gain ``K``."""

    x_star: np.ndarray
    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    residual: float


def section_model(env_id: str = "LCEBalloonJumpCycle-v0", x0=None, q: float = 1.0,
                  r: float = 1e-4, eps: float = 1e-6) -> SectionModel:
    """Newton on the exact section map of a one-decision-per-cycle env (copies of its batch,
    finite differences), then the discrete LQR gain for ``Q = q I``, ``R = r``."""
    import gymnasium as gym

    x = np.asarray(ORBIT_2505[:3] + ORBIT_2505[4:] if x0 is None else x0, float).copy()
    venv = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point")
    src = plant_of(venv, "section_model")
    if src.settings.decision != "cycle":
        raise ValueError(f"{env_id}: the section model needs decision='cycle' (one decision per "
                         f"maximum of r)")
    venv.reset(seed=0, options={"state": [x[0], x[1], x[2], 0.0, x[3]], "warmup": 0.0})
    base = src.snapshot([0])
    sim = src.clone([0], 6, parallel=False)

    def F(X: np.ndarray, U: np.ndarray) -> np.ndarray:
        m = len(X)
        sim.restore(base, slice(0, m), np.zeros(m, dtype=np.int64))
        sim.set_section_state(X, slice(0, m))
        sim.step(U.astype(np.float32), slice(0, m))
        return sim.section_state(slice(0, m))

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
    return SectionModel(x_star=x, A=A, B=B, K=Kg.ravel(), residual=res)
