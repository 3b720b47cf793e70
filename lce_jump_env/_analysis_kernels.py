"""Numba kernels of the analysis layer (the simulator's own kernels live in :mod:`.physics`).

One kernel so far: the two-trajectory conditional Lyapunov exponent, run for many pairs in
parallel with a single call (a Python loop over chunks would pay the parallel launch cost once
per chunk).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba import prange

from . import physics as ph

# cache=False: this module calls kernels of physics.py, and numba's cache does not notice edits
# to a cached kernel imported from another module (a stale cache would silently run old
# physics). No fastmath, as in physics.py: chaotic runs must be reproducible bit for bit.
pjit = nb.njit(cache=False, error_model="numpy", parallel=True)


@pjit
def lyapunov_pairs(S, M, T, H, P, t_end, tau, d0, U, rtol, atol, h_max, max_steps_chunk,
                   LOGS, DTS, N_REN, STATUS, EVR, N_EVR, record_mask):
    """Two-trajectory conditional Lyapunov exponent of the height, for each row in parallel.

    Row ``k``: reference state ``S[k]`` with modes ``M[k]`` at time ``T[k]``, step proposal
    ``H[k]``, parameters ``P[k]``; ``U[k]`` is the unit direction of the first displacement in
    ``(y, ydot)``. Both trajectories advance in chunks of ``tau`` to ``t_end``; after each
    chunk the ``(y, ydot)`` separation ``d`` is measured and, when both are in the same contact
    mode (or ``d > 1e4 d0``, or at the end), ``log(d/d0)`` and the time since the last
    renormalisation are stored in ``LOGS[k], DTS[k]`` and the partner is reset to distance
    ``d0`` along the separation with the reference's beating ``(r, rdot, phi)`` and light mode.
    ``N_REN[k]`` counts the stored entries; ``STATUS[k]`` is the first non-DONE integrator
    status (0 if none). The reference trajectory's events of the kinds in ``record_mask`` go to
    ``EVR[k]`` (as many as fit), their count to ``N_EVR[k]``: the regime of the very run whose
    exponent is measured (its chunked integration takes other steps than one long run).
    """
    n = S.shape[0]
    n_max = LOGS.shape[1]
    for k in prange(n):
        out = np.empty((0, ph.N_OUT_COLS))
        ev = np.empty((8, ph.N_EV_COLS))
        ev_ref = np.empty((64, ph.N_EV_COLS))
        n_rec = 0
        m_rec = EVR.shape[1]
        sa = S[k].copy()
        ma = M[k].copy()
        sb = sa.copy()
        sb[0] += d0 * U[k, 0]
        sb[1] += d0 * U[k, 1]
        mb = ma.copy()
        ph.initial_mode(sb, P[k], mb)
        mb[0] = ma[0]
        t = T[k]
        ha = H[k]
        hb = H[k]
        t_last = t
        nr = 0
        STATUS[k] = 0
        n_chunks = int(math.ceil((t_end - t) / tau - 1e-9))
        for c in range(n_chunks):
            t_next = min(t + tau, t_end) if c < n_chunks - 1 else t_end
            ra = ph.event_integrate(sa, ma, t, t_next, P[k], rtol, atol, ha, h_max, 0.0, 0.0, 0,
                                    out, ev_ref, t, record_mask, max_steps_chunk, -1)
            for j in range(ra[5]):
                if n_rec < m_rec:
                    for col in range(ph.N_EV_COLS):
                        EVR[k, n_rec, col] = ev_ref[j, col]
                    n_rec += 1
            rb = ph.event_integrate(sb, mb, t, t_next, P[k], rtol, atol, hb, h_max, 0.0, 0.0, 0,
                                    out, ev, np.inf, 0, max_steps_chunk, -1)
            if ra[0] != ph.DONE or rb[0] != ph.DONE:
                N_EVR[k] = n_rec
                STATUS[k] = ra[0] if ra[0] != ph.DONE else rb[0]
                break
            ha = ra[6]
            t = t_next
            dy = sb[0] - sa[0]
            dv = sb[1] - sa[1]
            d = math.sqrt(dy * dy + dv * dv)
            last = c == n_chunks - 1
            if d == 0.0:
                # merged to machine precision (superstable): count it and displace again
                if nr < n_max:
                    LOGS[k, nr] = math.log(1e-16)
                    DTS[k, nr] = t - t_last
                    nr += 1
                t_last = t
                for i in range(5):
                    sb[i] = sa[i]
                sb[0] += d0 * U[k, 0]
                sb[1] += d0 * U[k, 1]
                ph.initial_mode(sb, P[k], mb)
                mb[0] = ma[0]
                hb = ha
                continue
            if mb[1] == ma[1] or d > 1e4 * d0 or last:
                if nr < n_max:
                    LOGS[k, nr] = math.log(d / d0)
                    DTS[k, nr] = t - t_last
                    nr += 1
                t_last = t
                sb[0] = sa[0] + dy * (d0 / d)
                sb[1] = sa[1] + dv * (d0 / d)
                for i in range(2, 5):
                    sb[i] = sa[i]
                ph.initial_mode(sb, P[k], mb)
                mb[0] = ma[0]
                hb = ha
            else:
                hb = rb[6]
        N_REN[k] = nr
        N_EVR[k] = n_rec
