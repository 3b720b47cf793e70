"""Chaos measures: the conditional Lyapunov exponent of the height subsystem, the
two-trajectory method for maps, and the Gottwald-Melbourne 0-1 test.

* :func:`conditional_lyapunov` (the largest Lyapunov exponent of the height subsystem driven by
  the same beating, by the two-trajectory method with renormalisation), :func:`lyapunov_map`
  (the same method for maps, for validation) and :func:`zero_one_test` (Gottwald-Melbourne,
  defined in :mod:`lce_jump_env.series`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from .. import physics as ph
from ..params import BalloonParams, as_params, as_state
from ..series import zero_one_test
from .periods import classify

__all__ = [
    "zero_one_test",
    "lyapunov_map",
    "LyapunovResult",
    "conditional_lyapunov",
    "conditional_lyapunov_batch",
]


# --------------------------------------------------------------------------------------------
# Lyapunov exponents by the two-trajectory method
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LyapunovResult:
    """A largest-Lyapunov-exponent estimate.

    ``exponent`` per unit time (flows) or per iteration (maps); ``stderr`` from the spread of
    ``n_blocks`` block means; ``n_renorm`` renormalisations over ``duration``.
    """

    exponent: float
    stderr: float
    n_renorm: int
    duration: float
    d0: float
    method: str
    regime: "Regime | None" = None  # the regime of the measured run (flows only)

    def to_dict(self) -> dict[str, Any]:
        return dict(exponent=self.exponent, stderr=self.stderr, n_renorm=self.n_renorm,
                    duration=self.duration, d0=self.d0, method=self.method,
                    regime=None if self.regime is None else self.regime.to_dict())


def _block_stderr(logs: np.ndarray, dts: np.ndarray, n_blocks: int = 20) -> float:
    if logs.size < 2 * n_blocks:
        n_blocks = max(2, logs.size // 2)
    if logs.size < 4:
        return float("nan")
    idx = np.array_split(np.arange(logs.size), n_blocks)
    means = np.array([logs[i].sum() / dts[i].sum() for i in idx])
    return float(means.std(ddof=1) / math.sqrt(len(idx)))


def lyapunov_map(f: Callable[[np.ndarray], np.ndarray], x0, n_iter: int, *, d0: float = 1e-8,
                 transient: int = 100, seed: int = 0) -> LyapunovResult:
    """Largest Lyapunov exponent of a map ``x -> f(x)`` by two trajectories renormalised to
    ``d0`` after every iteration (Benettin's method without a tangent map).

    The same scheme as :func:`conditional_lyapunov`, for validating it on maps with known
    exponents (logistic map at r = 4: ln 2).
    """
    x = np.atleast_1d(np.asarray(x0, dtype=float)).copy()
    for _ in range(int(transient)):
        x = np.atleast_1d(f(x))
    u = np.random.default_rng(seed).standard_normal(x.size)
    u /= np.linalg.norm(u)
    xp = x + d0 * u
    logs = np.empty(int(n_iter))
    for i in range(int(n_iter)):
        x = np.atleast_1d(f(x))
        xp = np.atleast_1d(f(xp))
        dv = xp - x
        d = float(np.linalg.norm(dv))
        if not (d > 0.0 and math.isfinite(d)):
            raise FloatingPointError(
                f"lyapunov_map: the pair {'merged' if d == 0 else 'escaped'} at iteration {i}; "
                "choose a larger d0 (merged) or a smaller one (escaped)")
        logs[i] = math.log(d / d0)
        xp = x + dv * (d0 / d)
    dts = np.ones_like(logs)
    return LyapunovResult(float(logs.mean()), _block_stderr(logs, dts), int(n_iter),
                          float(n_iter), d0, "two-trajectory, renormalised every iteration")


def conditional_lyapunov_batch(params_list: Sequence[BalloonParams], states0=None, *,
                               t_end: float = 5000.0, transient: float = 1000.0,
                               d0: float = 1e-7, tau: float = 1.0, rtol: float = 1e-10,
                               atol: float = 1e-10, h_max: float = 0.5, seed: int = 0,
                               max_steps_per_unit: float = 2e4) -> list[LyapunovResult]:
    """Conditional largest Lyapunov exponent of the height dynamics, for many runs in parallel.

    The full system is autonomous, so its largest exponent is never negative (a shift along the
    beating gives 0). The beating ``(r, rdot, phi)`` does not depend on the height, so the
    height subsystem driven by a given beating has its own (conditional) exponents; this
    measures the largest one by the two-trajectory method: after ``transient``, a partner
    trajectory starts with the same ``(r, rdot, phi)`` and ``(y, ydot)`` displaced by ``d0`` in
    a random direction. Both are advanced together (one parallel numba kernel, both cores) in
    chunks of ``tau``; at the end of each chunk the ``(y, ydot)`` separation ``d`` is measured,
    ``log(d/d0)`` accumulated and the partner reset to distance ``d0`` along the current
    separation, with its beating copied from the reference so that it sees exactly the same
    ``r(t)``. The reference run's own events are classified too (``LyapunovResult.regime``):
    its chunked integration takes other steps than one long run from the same start, and in a
    multistable system may end on another attractor. Renormalisation is deferred while the two are in different contact modes (the
    map across the non-smooth contact switch is still linear in the limit of small ``d0``, but
    a reset must not move the partner across the switch). ``d0 = 1e-7`` sits well above the
    integrator's tolerance (1e-10) and well below the attractor's size.

    Returns one :class:`LyapunovResult` per run (exponent per unit time).
    """
    P = np.array([as_params(p).as_array() for p in params_list])
    n = P.shape[0]
    if states0 is None:
        S = np.array([as_state(None)] * n)
    else:
        S = np.array([as_state(s) for s in states0])
        if S.shape[0] == 1 and n > 1:
            S = np.repeat(S, n, axis=0)
    if not (t_end > transient >= 0 and tau > 0 and d0 > 0):
        raise ValueError("conditional_lyapunov: need t_end > transient >= 0, tau > 0, d0 > 0")
    # the kernels split their rows statically between the cores: a scattered order spreads
    # the cheap (periodic) and dear (chaotic) runs of a sweep evenly
    perm = np.random.default_rng(n).permutation(n)
    P, S = P[perm], S[perm]
    # settle the reference runs
    M = ph.initial_modes(S, P)
    T = np.zeros(n)
    H = np.full(n, 1e-3)
    EV = np.empty((n, 8, ph.N_EV_COLS))
    N_EV = np.zeros(n, dtype=np.int64)
    ST = np.zeros(n, dtype=np.int64)
    REC = np.full(n, np.inf)
    if transient > 0:
        ph.batch_integrate(S, M, T, np.full(n, float(transient)), H, P, rtol, atol, h_max, EV,
                           N_EV, ST, REC, 0, int(max_steps_per_unit * transient) + 10000, -1)
    from ..physics import lyapunov_pairs

    rng = np.random.default_rng(seed)
    U = rng.standard_normal((n, 2))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    U = U[perm]
    n_chunks = int(math.ceil((t_end - transient) / tau - 1e-9))
    LOGS = np.zeros((n, n_chunks))
    DTS = np.zeros((n, n_chunks))
    N_REN = np.zeros(n, dtype=np.int64)
    ST2 = np.zeros(n, dtype=np.int64)
    budget = int(max_steps_per_unit * tau) + 10000
    m_rec = int(1.5 * (t_end - transient)) + 64
    EVR = np.empty((n, m_rec, ph.N_EV_COLS))
    N_EVR = np.zeros(n, dtype=np.int64)
    mask = (1 << ph.APEX) | (1 << ph.R_MAX) | (1 << ph.LIGHT_ON)
    lyapunov_pairs(S, M, T, H, P, float(t_end), float(tau), float(d0), U, rtol, atol, h_max,
                   budget, LOGS, DTS, N_REN, ST2, EVR, N_EVR, mask)
    out = [None] * n
    for k in range(n):
        lg = LOGS[k, :N_REN[k]]
        dt = DTS[k, :N_REN[k]]
        status = ST[k] if ST[k] != ph.DONE else ST2[k]
        ev = EVR[k, :N_EVR[k]]
        kinds = ev[:, 0]
        reg = classify(ev[kinds == ph.R_MAX, 1:], ev[kinds == ph.APEX, 1:3],
                       int(np.sum(kinds == ph.LIGHT_ON)), status=int(status))
        if status != ph.DONE or lg.size == 0:
            out[perm[k]] = LyapunovResult(float("nan"), float("nan"), int(lg.size),
                                          float(dt.sum()), d0,
                                          f"failed: {ph.STATUS_NAMES[status]}", reg)
            continue
        out[perm[k]] = LyapunovResult(float(lg.sum() / dt.sum()), _block_stderr(lg, dt),
                                      int(lg.size), float(dt.sum()), d0,
                                      f"two-trajectory on (y, ydot) with shared beating, "
                                      f"renormalised every {tau:g} time units (DOP853 event "
                                      f"integrator, rtol = atol = {rtol:g})", reg)
    return out


def conditional_lyapunov(params: BalloonParams | None = None, state0=None, **kw) -> LyapunovResult:
    """Conditional largest Lyapunov exponent of the height dynamics for one run.

    See :func:`conditional_lyapunov_batch` for the method and the keyword arguments.
    """
    return conditional_lyapunov_batch([as_params(params)], None if state0 is None else [state0],
                                      **kw)[0]
