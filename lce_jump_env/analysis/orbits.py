"""Periodic orbits of the jumping: finding one, and its Poincare data at the apexes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .periods import detect_period
from ..params import BalloonParams, as_params, as_state
from ..simulate import simulate

__all__ = ["PeriodicOrbit", "find_periodic_orbit"]


@dataclass(frozen=True)
class PeriodicOrbit:
    """A periodic jumping orbit, given by its state at one apex.

    ``state`` is ``(y, ydot, r, rdot, phi)`` at an apex (``ydot = 0``); ``apex_heights`` holds
    the ``period`` apex heights of one cycle, starting with the next apex after ``state``;
    ``cycle_time`` is the time one cycle takes.
    """

    params: BalloonParams
    state: np.ndarray
    period: int
    apex_heights: np.ndarray
    cycle_time: float


def find_periodic_orbit(params: BalloonParams | None = None, *, period: int | None = None,
                        max_period: int = 8,
                        t_settle: float = 3000.0, n_tries: int = 64, perturbation: float = 1e-6,
                        seed: int = 0, tol: float = 1e-7, rtol: float = 1e-12) -> PeriodicOrbit:
    """Find a stable periodic jumping orbit by simulation from perturbed default starts.

    Attractor selection is sensitive here (fractal basins), so starts are the default state
    perturbed in ``y`` by ``perturbation * N(0, 1)`` until one settles, within ``t_settle``, on a
    period ``<= max_period`` of the apex heights (exactly ``period`` when given). The orbit is
    then polished by running it on for more cycles at tolerance ``rtol``.

    Raises
    ------
    RuntimeError
        if no start of ``n_tries`` settles on a periodic orbit.
    """
    p = as_params(params)
    rng = np.random.default_rng(seed)
    base = as_state(None)
    for i in range(n_tries):
        s0 = base.copy()
        if i:
            s0[0] += perturbation * rng.standard_normal()
        tr = simulate(p, t_settle, state0=s0, events_only=True, transient=0.5 * t_settle,
                      rtol=1e-10, atol=1e-10)
        k = detect_period(tr.apex_heights, max_period=max(max_period, period or 0), rtol=tol, atol=tol)
        if k is None or (period is not None and k != period):
            continue
        apex = tr.event_states("apex")[-k - 1]  # t, y, ydot, r, rdot, phi
        t_apex = apex[0]
        state = apex[1:].copy()
        # polish: follow the orbit on at a tight tolerance and take the apex a few cycles later
        tr2 = simulate(p, t_apex + 40.0 * max(k, 1) * 4.0, t0=t_apex, state0=state,
                       events_only=True, rtol=rtol, atol=rtol)
        ev = tr2.event_states("apex")
        n = (ev.shape[0] // k - 2) * k
        if n <= 0:
            continue
        state = ev[n - 1, 1:].copy()
        heights = ev[n:n + k, 1].copy()
        cycle = float(ev[n - 1 + k, 0] - ev[n - 1, 0])
        return PeriodicOrbit(params=p, state=state, period=k, apex_heights=heights,
                             cycle_time=cycle)
    which = f"period {period}" if period is not None else f"period <= {max_period}"
    raise RuntimeError(f"no periodic orbit ({which}) reached from {n_tries} starts "
                       f"at {p}; the parameters may give only chaotic jumping")
