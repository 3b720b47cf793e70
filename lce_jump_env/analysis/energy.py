"""The energy balance: the work of the Hertz contact force and of the air damping over a
time window or over one cycle of a periodic orbit (:func:`work_balance`, :func:`cycle_work`),
and the resting radii."""

from __future__ import annotations

import math
from dataclasses import dataclass
import numpy as np

from ..params import BalloonParams, as_params, as_state, equilibrium_radius
from .periods import PERIOD_TOL, Regime, classify_trajectory, poincare_section

__all__ = [
    "hertz_force",
    "WorkBalance",
    "work_from_samples",
    "work_balance",
    "cycle_work",
    "window_work_series",
    "orbit_window_work",
    "lit_equilibrium_radius",
]


# --------------------------------------------------------------------------------------------
# Energy balance: work of the Hertz contact force and of the air damping
# --------------------------------------------------------------------------------------------
def hertz_force(y, r, E: float) -> np.ndarray:
    """Hertz contact force per unit mass, Eq. 1: ``(4/3) E sqrt(r) (r - y)^(3/2)`` for ``y <= r``."""
    y = np.asarray(y, dtype=float)
    r = np.asarray(r, dtype=float)
    d = np.clip(r - y, 0.0, None)
    return (4.0 / 3.0) * E * np.sqrt(r) * d * np.sqrt(d)


@dataclass(frozen=True)
class WorkBalance:
    """Work of the forces on the balloon's height over ``[t_start, t_end]`` (per unit mass,
    dimensionless as Eq. 15).

    ``hertz_work`` is the net work of the Hertz contact force (positive when the contacts feed
    energy into the jumping), split into ``hertz_compression`` (negative: while the balloon
    sinks into the substrate) and ``hertz_restitution`` (positive: while it is pushed off).
    ``damping_work`` is the magnitude of the (always negative) work of the air damping
    ``-beta ydot``. ``delta_energy`` is the change of the mechanical energy
    ``ydot^2/2 + g y`` over the window: energy conservation demands
    ``hertz_work - damping_work = delta_energy``, and ``residual`` is the discrepancy left by the
    quadrature (a check of the numbers, not physics).
    """

    t_start: float
    t_end: float
    hertz_work: float
    hertz_compression: float
    hertz_restitution: float
    damping_work: float
    delta_energy: float
    residual: float
    n_contacts: int

    def to_dict(self) -> dict[str, float]:
        return dict(t_start=self.t_start, t_end=self.t_end, hertz_work=self.hertz_work,
                    damping_work=self.damping_work, hertz_compression=self.hertz_compression,
                    hertz_restitution=self.hertz_restitution, delta_energy=self.delta_energy,
                    residual=self.residual, n_contacts=self.n_contacts)


def _trapz(f: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))


def work_from_samples(t, y, ydot, r, params: BalloonParams) -> WorkBalance:
    """Work integrals from a densely sampled time history (trapezoidal rule).

    The samples must resolve the contacts (a contact lasts about 0.06 time units at
    ``E = 1e4``; ``dt = 1e-4`` gives hundreds of samples per contact).
    """
    p = as_params(params)
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    ydot = np.asarray(ydot, float)
    r = np.asarray(r, float)
    if t.size < 3:
        raise ValueError("work_from_samples needs at least 3 samples")
    F = hertz_force(y, r, p.E)
    P_h = F * ydot
    W_h = _trapz(P_h, t)
    W_c = _trapz(np.minimum(P_h, 0.0), t)
    W_r = _trapz(np.maximum(P_h, 0.0), t)
    W_d = p.beta * _trapz(ydot * ydot, t)
    dE = (0.5 * ydot[-1] ** 2 + p.g * y[-1]) - (0.5 * ydot[0] ** 2 + p.g * y[0])
    inside = F > 0
    n_contacts = int(np.sum(inside[1:] & ~inside[:-1]) + (1 if inside[0] else 0))
    return WorkBalance(float(t[0]), float(t[-1]), W_h, W_c, W_r, float(W_d), float(dE),
                       float(W_h - W_d - dE), n_contacts)


def work_balance(params: BalloonParams | None, window: tuple[float, float], state0=None, *,
                 t0: float = 0.0, dt: float = 1e-4, rtol: float = 1e-10, atol: float = 1e-10,
                 return_samples: bool = False):
    """Work of the Hertz force and of the damping over ``window = (t1, t2)`` of the run from
    ``state0`` at ``t0``.

    The run is sampled every ``dt`` inside the window from the event integrator's dense output
    (7th order), and the works are integrated with the trapezoidal rule. With
    ``return_samples`` returns ``(WorkBalance, Trajectory)``.
    """
    from ..simulate import simulate

    p = as_params(params)
    t1, t2 = float(window[0]), float(window[1])
    if not (math.isfinite(t1) and math.isfinite(t2) and t0 <= t1 < t2):
        raise ValueError(f"window must satisfy t0 <= t1 < t2, got t0={t0}, window=({t1}, {t2})")
    if t1 > t0:
        pre = simulate(p, t1, state0=state0, t0=t0, events_only=True, rtol=rtol, atol=atol)
        s1 = pre.final_state
    else:
        s1 = as_state(state0)
    tr = simulate(p, t2, state0=s1, t0=t1, dt_out=dt, rtol=rtol, atol=atol)
    t, y, yd, r = tr.t, tr.y, tr.ydot, tr.r
    # make the window's ends exact: the start state and the final state
    if t.size == 0 or t[0] > t1 + 1e-12:
        t = np.concatenate([[t1], t])
        y = np.concatenate([[s1[0]], y])
        yd = np.concatenate([[s1[1]], yd])
        r = np.concatenate([[s1[2]], r])
    if t[-1] < t2 - 1e-12:
        fs = tr.final_state
        t = np.concatenate([t, [t2]])
        y = np.concatenate([y, [fs[0]]])
        yd = np.concatenate([yd, [fs[1]]])
        r = np.concatenate([r, [fs[2]]])
    wb = work_from_samples(t, y, yd, r, p)
    return (wb, tr) if return_samples else wb


def cycle_work(params: BalloonParams | None, state0=None, *, t_settle: float = 3000.0,
               t_record: float = 1000.0, dt: float = 1e-4, rtol: float = 1e-10,
               atol: float = 1e-10, tol: float = PERIOD_TOL) -> tuple[Regime, WorkBalance | None]:
    """The regime reached from ``state0`` and, if periodic, the work balance over one cycle.

    Runs to ``t_settle + t_record``, classifies on the section after ``t_settle`` and integrates
    the works over the last whole cycle (from the section point ``period`` beats before the
    last one to the last one). On a periodic orbit ``hertz_work == damping_work``.
    """
    from ..simulate import simulate

    p = as_params(params)
    tr = simulate(p, t_settle + t_record, state0=state0, events_only=True, transient=t_settle,
                  rtol=rtol, atol=atol)
    reg = classify_trajectory(tr, tol=tol)
    if reg.kind != "periodic":
        return reg, None
    sec = poincare_section(tr, "r_max", t_settle)
    a = sec[-1 - reg.period]
    wb = work_balance(p, (a[0], sec[-1, 0]), state0=a[1:], t0=a[0], dt=dt, rtol=rtol, atol=atol)
    return reg, wb


def window_work_series(params: BalloonParams | None, state0, t0: float, n_windows: int,
                       window: float, *, dt: float = 1e-4, rtol: float = 1e-10,
                       atol: float = 1e-10) -> list[WorkBalance]:
    """Work balances over ``n_windows`` consecutive windows ``[t0 + k w, t0 + (k+1) w]`` of the
    run from ``state0`` at ``t0`` (each window sampled every ``dt``; the run is carried on from
    window to window without restarting the integrator's state)."""
    p = as_params(params)
    if n_windows < 1 or not window > 0:
        raise ValueError("need n_windows >= 1 and window > 0")
    s = as_state(state0)
    out = []
    t = float(t0)
    for _ in range(int(n_windows)):
        wb, tr = work_balance(p, (t, t + window), state0=s, t0=t, dt=dt, rtol=rtol, atol=atol,
                              return_samples=True)
        out.append(wb)
        s = tr.final_state
        t += window
    return out


def orbit_window_work(params: BalloonParams | None, state0, cycle_time: float, window: float,
                      *, dt: float = 1e-4, step: float = 0.01, rtol: float = 1e-10,
                      atol: float = 1e-10) -> dict[str, np.ndarray]:
    """Work over every window of length ``window`` starting within one cycle of a periodic
    orbit (``state0`` on the orbit), for start phases ``step`` apart.

    Returns arrays ``start`` (time after ``state0``), ``hertz`` and ``damping`` (magnitude):
    the range of values a window of that length can show on that orbit.
    """
    from ..simulate import simulate

    p = as_params(params)
    if not (cycle_time > 0 and window > 0 and step >= dt > 0):
        raise ValueError("need cycle_time > 0, window > 0 and step >= dt > 0")
    tr = simulate(p, cycle_time + window + 2 * dt, state0=state0, dt_out=dt, rtol=rtol,
                  atol=atol)
    F = hertz_force(tr.y, tr.r, p.E)
    ph_ = F * tr.ydot
    pd = p.beta * tr.ydot * tr.ydot
    dtt = np.diff(tr.t)
    Wh = np.concatenate([[0.0], np.cumsum(0.5 * (ph_[1:] + ph_[:-1]) * dtt)])
    Wd = np.concatenate([[0.0], np.cumsum(0.5 * (pd[1:] + pd[:-1]) * dtt)])
    starts = np.arange(0.0, cycle_time, step) + tr.t[0]
    ends = starts + window
    # the cumulative works interpolated at the exact window ends (a window end inside a contact
    # would otherwise carry a whole sample's worth of the large contact power)
    return dict(start=starts - tr.t[0],
                hertz=np.interp(ends, tr.t, Wh) - np.interp(starts, tr.t, Wh),
                damping=np.interp(ends, tr.t, Wd) - np.interp(starts, tr.t, Wd))


def lit_equilibrium_radius(params: BalloonParams | None = None) -> float:
    """Radius at rest under steady light (phi = I/(1 + I)): the root of
    ``n1 - P_ext r^3 - 2 V_L (r - 1 - eps_L)/(1 + eps_L) = 0`` with ``eps_L = -C0 phi``.

    If it lies above ``R_p`` the coating of a balloon at rest stays open: a lit balloon at rest
    is a second resting state besides the dark one (below ``R_p``), and the beating must be
    started by a large enough initial swing.
    """
    p = as_params(params)
    return equilibrium_radius(p, p.I / (1.0 + p.I))
