"""The discrete linear-quadratic regulator, the one Riccati recursion of every controller."""

from __future__ import annotations

import numpy as np

__all__ = ["dlqr"]


def dlqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, iters: int = 2000
         ) -> tuple[np.ndarray, np.ndarray]:
    """The gain ``K`` and the cost-to-go ``P`` of ``x' = A x + B u`` under the cost
    ``sum x Q x + u R u``: ``iters`` steps of the Riccati recursion from ``P = Q``.

    The optimal action is ``u = -K x``; ``x P x`` is the cost-to-go of ``x``. A fixed number of
    steps (not a convergence test) keeps the result the same bit for bit on every machine.
    """
    A, B, Q, R = (np.asarray(m, dtype=float) for m in (A, B, Q, R))
    P = Q.copy()
    K = np.zeros((B.shape[1], A.shape[0]))
    for _ in range(iters):
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P = Q + A.T @ P @ (A - B @ K)
    return K, P
