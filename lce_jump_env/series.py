"""Tests on a sequence of returns (apex heights, section points): its period and the
Gottwald-Melbourne 0-1 test for chaos.

Plain numpy on arrays; the plant model (:meth:`lce_jump_env.plant.BalloonBatch.episode_metrics`)
and the analysis layer (:mod:`lce_jump_env.analysis`, which re-exports both) use them.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

__all__ = ["detect_period", "detect_period_rows", "zero_one_test"]


# --------------------------------------------------------------------------------------------
# Periods of return sequences
# --------------------------------------------------------------------------------------------
def detect_period(seq, *, max_period: int = 32, rtol: float = 1e-6, atol: float = 1e-6,
                  n_check: int | None = None) -> int | None:
    """Smallest period ``k <= max_period`` of the tail of a return sequence, or ``None``.

    A sequence has period ``k`` when its last ``n_check`` values (default ``max(4 k, 16)``, at
    most all but ``k``) each repeat the value ``k`` returns earlier within
    ``atol + rtol |h|``.

    >>> detect_period([1.0, 2.0] * 20)
    2
    >>> detect_period(np.random.default_rng(0).random(100)) is None
    True
    """
    h = np.asarray(seq, dtype=float).ravel()
    return detect_period_rows(h[:, None], max_period=max_period, rtol=rtol, atol=atol,
                              n_check=n_check)


def detect_period_rows(rows, *, max_period: int = 32, rtol: float = 1e-6, atol: float = 1e-6,
                       n_check: int | None = None) -> int | None:
    """:func:`detect_period` for a sequence of vectors (rows), e.g. section points ``(y, ydot)``.

    Every component must repeat within ``atol + rtol |x|`` for the period to count.
    """
    h = np.asarray(rows, dtype=float)
    if h.ndim == 1:
        h = h[:, None]
    if h.ndim != 2:
        raise ValueError(f"detect_period_rows: expected a 1-D or 2-D array, got shape {h.shape}")
    if not np.all(np.isfinite(h)):
        raise ValueError("detect_period: the sequence has non-finite values")
    n = h.shape[0]
    for k in range(1, max_period + 1):
        m = n_check if n_check is not None else max(4 * k, 16)
        m = min(m, n - k)
        if m < max(2 * k, 4):
            break
        a = h[-m:]
        b = h[-m - k:-k]
        if np.all(np.abs(a - b) <= atol + rtol * np.abs(a)):
            return k
    return None




# --------------------------------------------------------------------------------------------
# The 0-1 test for chaos
# --------------------------------------------------------------------------------------------
def zero_one_test(seq, *, n_c: int = 100, seed: int = 0, n_cut: int | None = None,
                  c: Sequence[float] | None = None) -> float:
    """Gottwald-Melbourne 0-1 test for chaos (correlation method), median over frequencies.

    For each frequency ``c`` drawn uniformly in ``(pi/5, 4 pi/5)`` (avoiding resonances near 0
    and pi), the translation variables ``p(n) = sum_j phi_j cos(j c)``, ``q(n) = sum_j phi_j
    sin(j c)`` give the mean square displacement ``M(n)``; its oscillatory part ``(E phi)^2
    (1 - cos n c)/(1 - cos c)`` is removed and ``K_c`` is the correlation of ``D(n)`` with ``n``
    for ``n <= n_cut`` (default ``N/10``). ``K`` is near 1 for chaotic sequences (diffusive
    ``p, q``) and near 0 for regular ones (bounded ``p, q``).

    References: G. A. Gottwald, I. Melbourne, SIAM J. Appl. Dyn. Syst. 8, 129 (2009).
    """
    phi = np.asarray(seq, dtype=float).ravel()
    if not np.all(np.isfinite(phi)):
        raise ValueError("zero_one_test: the sequence has non-finite values")
    N = phi.size
    if N < 50:
        raise ValueError(f"zero_one_test needs at least 50 values, got {N}")
    n_cut = max(5, N // 10) if n_cut is None else int(n_cut)
    if not 2 <= n_cut < N // 2:
        raise ValueError(f"n_cut must be in [2, N/2), got {n_cut}")
    if c is None:
        cs = np.random.default_rng(seed).uniform(np.pi / 5, 4 * np.pi / 5, n_c)
    else:
        cs = np.asarray(c, dtype=float).ravel()
    j = np.arange(1, N + 1)
    n = np.arange(1, n_cut + 1)
    mean2 = phi.mean() ** 2
    m_len = N - n_cut
    # translation variables for every frequency at once: (n_c, N)
    p = np.cumsum(phi * np.cos(np.outer(cs, j)), axis=1)
    q = np.cumsum(phi * np.sin(np.outer(cs, j)), axis=1)
    M = np.empty((cs.size, n_cut))
    for a, nn in enumerate(n):
        dp = p[:, nn:nn + m_len] - p[:, :m_len]
        dq = q[:, nn:nn + m_len] - q[:, :m_len]
        M[:, a] = np.mean(dp * dp + dq * dq, axis=1)
    D = M - mean2 * (1.0 - np.cos(np.outer(cs, n))) / (1.0 - np.cos(cs))[:, None]
    Dc = D - D.mean(axis=1, keepdims=True)
    nc = n - n.mean()
    den = np.sqrt(np.sum(Dc * Dc, axis=1) * np.sum(nc * nc))
    ks = np.where(den > 0, (Dc @ nc) / np.where(den > 0, den, 1.0), 0.0)
    return float(np.median(ks))


