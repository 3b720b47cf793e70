"""``simulate()``: the Python face of the kernels, returning a :class:`Trajectory`."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from . import physics as ph
from .params import BalloonParams, as_params, as_state

__all__ = ["simulate", "Trajectory", "SimulationError", "EVENT_RTOL", "EVENT_ATOL",
           "EVENT_RTOL_FAST", "H_MAX", "MAX_EVENTS", "EVENT_RATE"]

#: Default tolerances of the event integrator (see ``lce-jump bench`` for the speed-accuracy
#: curve behind this choice).
EVENT_RTOL = 1e-10
EVENT_ATOL = 1e-10
#: A faster setting of the tolerances (``simulate(..., rtol=EVENT_RTOL_FAST,
#: atol=EVENT_RTOL_FAST)``, nothing else changes). In ``lce-jump bench`` (I = 0.47, default
#: start) it takes 1.5x fewer step attempts than the default over the first 50 time units and
#: 1.2x fewer over the 1000-unit run (this I is multistable: the run's attractor, and so its
#: cost, depends on the tolerance), with a state error at t = 50 of 5e-7 against the 1.1e-8 of
#: the default (the paper's RK4 at h = 1e-4: 4e-3). Chaos
#: amplifies any error over longer runs, and the error does not fall monotonically with the
#: tolerance (5e-9 gives 8e-6 there, 1e-8 gives 1.4e-5); the defaults stay what every result of
#: this package was computed with.
EVENT_RTOL_FAST = 3e-9
#: Largest step of the event integrator; a beating cycle lasts about 3.7 time units.
H_MAX = 0.5

_BLOCK = 65536  # rows per buffer block


class SimulationError(RuntimeError):
    """The integration could not continue (non-finite state, step underflow, r <= 0, budget)."""


@dataclass
class Trajectory:
    """A simulated run: sampled time histories and the located events.

    Time histories (``t, y, ydot, r, rdot, phi, lit``) are sampled every ``dt_out`` after the
    transient (empty in events-only mode). Event arrays are exact event times from the integrator
    (located crossings for ``method="event"``, interpolated between steps for ``"rk4"``).
    """

    params: BalloonParams
    method: str
    state0: np.ndarray
    t0: float
    t_end: float
    transient: float
    t: np.ndarray
    y: np.ndarray
    ydot: np.ndarray
    r: np.ndarray
    rdot: np.ndarray
    phi: np.ndarray
    lit: np.ndarray
    events: np.ndarray  # (n, 7): kind, t, y, ydot, r, rdot, phi
    final_state: np.ndarray
    final_mode: np.ndarray  # (lit, contact) at t_end
    n_steps: int
    n_rejected: int
    wall_time: float
    settings: dict[str, Any] = field(default_factory=dict)

    def _kind(self, kind: int) -> np.ndarray:
        return self.events[self.events[:, 0] == kind]

    def event_states(self, name: str) -> np.ndarray:
        """States ``(t, y, ydot, r, rdot, phi)`` at every event of one kind, e.g. ``"r_max"``."""
        try:
            kind = ph.EVENT_NAMES.index(name)
        except ValueError:
            raise ValueError(f"unknown event kind {name!r}; expected one of {ph.EVENT_NAMES}") from None
        return self._kind(kind)[:, 1:]

    @property
    def apex_times(self) -> np.ndarray:
        """Times of the maxima of y in flight."""
        return self._kind(ph.APEX)[:, 1]

    @property
    def apex_heights(self) -> np.ndarray:
        """Heights of the maxima of y in flight (the jump heights)."""
        return self._kind(ph.APEX)[:, 2]

    @property
    def contact_onsets(self) -> np.ndarray:
        """Times at which the balloon touches the substrate (y falls to r)."""
        return self._kind(ph.CONTACT_ON)[:, 1]

    @property
    def contact_ends(self) -> np.ndarray:
        """Times at which the balloon takes off (y rises above r)."""
        return self._kind(ph.CONTACT_OFF)[:, 1]

    @property
    def light_on_times(self) -> np.ndarray:
        """Times at which r rises above R_p and the coating opens."""
        return self._kind(ph.LIGHT_ON)[:, 1]

    @property
    def light_off_times(self) -> np.ndarray:
        """Times at which r falls to R_p and the coating shuts."""
        return self._kind(ph.LIGHT_OFF)[:, 1]

    @property
    def switch_times(self) -> np.ndarray:
        """Times of every light switch, on or off, in order."""
        m = (self.events[:, 0] == ph.LIGHT_ON) | (self.events[:, 0] == ph.LIGHT_OFF)
        return self.events[m, 1]

    @property
    def rmax_times(self) -> np.ndarray:
        """Times of the maxima of r: one per beating cycle (the Poincare stroboscope)."""
        return self._kind(ph.R_MAX)[:, 1]

    def __repr__(self) -> str:
        return (f"Trajectory(method={self.method!r}, t=[{self.t0:g}, {self.t_end:g}], "
                f"samples={self.t.size}, apexes={self.apex_heights.size}, "
                f"steps={self.n_steps}, wall={self.wall_time:.3g}s)")


def _check_positive(name: str, v: float) -> float:
    v = float(v)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite positive number, got {v!r}")
    return v


#: largest stored time history (bytes; 7 floats per row), checked before anything is allocated
MAX_OUTPUT_BYTES = 1 << 30
#: longest run, ``t_end - t0``: the step budget and the step count stay exact 64-bit integers
MAX_T_SPAN = 1e12
#: largest number of RK4 steps of one run
MAX_RK4_STEPS = 1 << 53
#: most events one run keeps (default of ``simulate(..., max_events=)``): 7 floats each, 0.56 GB,
#: and twice that for a moment while the blocks are joined at the end
MAX_EVENTS = 10_000_000
#: events per time unit the check before a run assumes: a beating cycle (about 3.7 time units)
#: has six (apex, contact on and off, light on and off, r maximum); over the paper's ranges
#: (``analysis.PAPER_RANGES``, each end, I = 0.5 otherwise) the most is 1.8
EVENT_RATE = 2.0
#: largest ``dt * omega_c`` RK4 accepts, ``omega_c`` the contact's frequency (below); RK4 is
#: unstable on an oscillation above 2.83, and above 1 it resolves an impact in under ~3 steps
RK4_CONTACT_LIMIT = 1.0


def contact_frequency(E: float, r: float = 1.6, v: float = 5.0) -> float:
    """Highest frequency of the Hertz contact (Eq. 1) for an impact at speed ``v``.

    The force ``(4/3) E sqrt(r) d^(3/2)`` has stiffness ``2 E sqrt(r) d^(1/2)`` at indentation
    ``d``; an impact at speed ``v`` reaches ``d = (15 v^2 / (16 E sqrt(r)))^(2/5)`` (energy
    balance), so ``omega_c = sqrt(2 E sqrt(r) sqrt(d))``, which grows like ``E^(2/5)``. The
    defaults (a large radius and a fast impact for this model) make it an upper estimate.
    """
    d = (15.0 * v * v / (16.0 * E * math.sqrt(r))) ** 0.4
    return math.sqrt(2.0 * E * math.sqrt(r) * math.sqrt(d))


def _check_output_size(t_from: float, t_end: float, dt_out: float) -> None:
    rows = (t_end - t_from) / dt_out
    need = rows * ph.N_OUT_COLS * 8
    if need > MAX_OUTPUT_BYTES:
        raise ValueError(
            f"the time history from t = {t_from:g} to {t_end:g} every {dt_out:g} would be "
            f"{rows:.3g} rows ({need / 2**30:.3g} GiB), above the limit of "
            f"{MAX_OUTPUT_BYTES / 2**30:g} GiB (simulate.MAX_OUTPUT_BYTES): pass a larger dt_out, "
            f"a transient, a shorter run, or events_only=True")


def _check_events(t_from: float, t_end: float, max_events: float) -> None:
    n = EVENT_RATE * (t_end - t_from)
    size = n * ph.N_EV_COLS * 8
    size_text = f"{size / 1e9:.3g} GB" if size >= 1e8 else f"{size / 1e6:.3g} MB"
    if n > max_events:
        raise ValueError(
            f"the run keeps its events from t = {t_from:g} to {t_end:g}: about {n:.3g} events "
            f"({EVENT_RATE:g} per time unit, {size_text}), above the "
            f"limit max_events = {max_events:.3g} (simulate.MAX_EVENTS): choose a shorter run "
            f"or a longer transient (nothing before it is kept), or raise max_events "
            f"(lce-jump simulate --max-events)")


def _raise_status(status: int, t: float, method: str) -> None:
    hint = {
        ph.NONFINITE: "the parameters may make the dynamics blow up",
        ph.STEP_UNDERFLOW: "loosen rtol/atol or check the parameters",
        ph.NONPHYSICAL: "the balloon collapsed; check n1, P_ext and V_L",
        ph.MAX_STEPS: "raise max_steps or shorten t_end",
    }.get(status, "")
    raise SimulationError(f"{method} integration stopped at t = {t:.6g}: "
                          f"{ph.STATUS_NAMES[status]}; {hint}")


def _raise_events(n: int, t: float, max_events: float, method: str) -> None:
    raise SimulationError(f"{method} integration stopped at t = {t:.6g}: {n} events kept, above "
                          f"the limit max_events = {max_events:.3g} (this run has more than "
                          f"{EVENT_RATE:g} per time unit): choose a shorter run or a longer "
                          f"transient, or raise max_events (lce-jump simulate --max-events)")


class _Rows:
    """A growable list of row blocks: nothing is ever copied until the end."""

    def __init__(self, cols: int, enabled: bool = True):
        self.cols = cols
        self.blocks: list[np.ndarray] = []
        self.buf = np.empty((_BLOCK if enabled else 0, cols))
        self.n = 0

    def keep(self, n: int) -> None:
        if n:
            self.blocks.append(self.buf[:n].copy())
            self.n += n

    def array(self) -> np.ndarray:
        return np.concatenate(self.blocks) if self.blocks else np.empty((0, self.cols))


def simulate(
    params: BalloonParams | Mapping[str, float] | None = None,
    t_end: float = 200.0,
    *,
    method: str = "event",
    dt: float = 1e-4,
    state0: Any = None,
    t0: float = 0.0,
    rtol: float = EVENT_RTOL,
    atol: float = EVENT_ATOL,
    h_max: float = H_MAX,
    dt_out: float | None = 0.01,
    events_only: bool = False,
    transient: float = 0.0,
    locate_switch: bool = False,
    max_steps: int | None = None,
    max_events: float = MAX_EVENTS,
) -> Trajectory:
    """Simulate the LCE balloon from ``t0`` to ``t_end``.

    Parameters
    ----------
    params : BalloonParams, mapping or None
        Model parameters; default the paper's Section 4 base (``I = 0.5``).
    t_end : float
        Final (dimensionless) time.
    method : {"event", "rk4"}
        ``"event"`` (default): adaptive Dormand-Prince 5(4) with phi in closed form, stopping
        exactly at every light switch and contact change. ``"rk4"``: the paper's fixed-step RK4
        with step ``dt``, light decided at the start of each step.
    dt : float
        RK4 step (the paper uses 1e-4); ``t_end`` is rounded up to a whole number of steps.
        Ignored by ``"event"``.
    state0 : sequence of 5 floats, mapping or None
        Initial ``(y, ydot, r, rdot, phi)``; default :data:`~lce_jump_env.params.DEFAULT_STATE0`,
        the stress-free balloon released from rest 0.5 above contact.
    rtol, atol, h_max : float
        Tolerances and largest step of the event integrator.
    dt_out : float or None
        Spacing of the stored time history (rounded to a multiple of ``dt`` for RK4). ``None``
        stores every RK4 step.
    events_only : bool
        Store only the events (apexes, contacts, switches, radius maxima): about 2 per time unit
        (112 bytes), so memory grows with the length of the run, up to ``max_events``.
    transient : float
        Nothing before ``t0 + transient`` is stored.
    locate_switch : bool
        RK4 only: split the step that crosses ``R_p`` at the crossing.
    max_steps : int or None
        Budget of integrator steps (default: unlimited for RK4, 1e4 per time unit for event).
    max_events : float
        Most events the run may keep (default :data:`MAX_EVENTS`; ``math.inf``: no limit). A
        run expected to keep more (:data:`EVENT_RATE` per time unit after the transient) is
        refused before it starts, and one that keeps more stops with a :class:`SimulationError`.

    Returns
    -------
    Trajectory
    """
    p = as_params(params)
    s = as_state(state0)
    state_start = s.copy()
    t0 = float(t0)
    t_end = float(t_end)
    if not (math.isfinite(t0) and math.isfinite(t_end) and t_end > t0):
        raise ValueError(f"need finite t0 < t_end, got t0={t0!r}, t_end={t_end!r}")
    if t_end - t0 > MAX_T_SPAN or max(abs(t0), abs(t_end)) > MAX_T_SPAN:
        raise ValueError(f"t0 = {t0:g} to t_end = {t_end:g} is beyond the longest run, "
                         f"{MAX_T_SPAN:g} time units (at about 1e5 time units per second that is "
                         f"months of computing): choose a shorter run")
    transient = float(transient)
    if not (math.isfinite(transient) and transient >= 0):
        raise ValueError(f"transient must be >= 0, got {transient!r}")
    record_from = t0 + transient
    max_events = float(max_events)
    if not max_events >= 1:
        raise ValueError(f"max_events must be >= 1 (math.inf for no limit), got {max_events!r}")
    _check_events(max(record_from, t0), t_end, max_events)
    if method not in ("event", "rk4"):
        raise ValueError(f"unknown method {method!r}; expected 'event' or 'rk4'")
    if dt_out is not None and not events_only:
        dt_out = _check_positive("dt_out", dt_out)
    if not events_only:
        if dt_out is not None:
            _check_output_size(max(record_from, t0), t_end, dt_out)
        elif method == "rk4":
            _check_output_size(max(record_from, t0), t_end, _check_positive("dt", dt))
    pa = p.as_array()
    outs = _Rows(ph.N_OUT_COLS, enabled=not events_only)
    evs = _Rows(ph.N_EV_COLS)
    mode = np.zeros(2, dtype=np.int64)
    wall0 = time.perf_counter()
    settings: dict[str, Any]
    if method == "rk4":
        dt = _check_positive("dt", dt)
        steps = (t_end - t0) / dt
        if steps > MAX_RK4_STEPS or t0 + dt == t0 or t_end - dt == t_end:
            raise ValueError(f"rk4 step dt = {dt:g} over t = {t0:g}..{t_end:g} is {steps:.3g} steps "
                             f"(at most {MAX_RK4_STEPS:.3g}, and t + dt must differ from t): "
                             f"choose a larger dt (the paper's is 1e-4)")
        h_omega = dt * contact_frequency(p.E, max(s[2], 1.6), max(5.0, abs(s[1])))
        if h_omega > RK4_CONTACT_LIMIT:
            raise ValueError(
                f"rk4 step dt = {dt:g} is too large for the contact stiffness E = {p.E:g}: "
                f"dt * omega_c = {h_omega:.3g} > {RK4_CONTACT_LIMIT:g} (omega_c = "
                f"{h_omega / dt:.3g}, the Hertz contact's frequency, grows like E^(2/5)), where "
                f"RK4 resolves an impact in a few steps or goes unstable and its result is "
                f"wrong. Use dt <= {RK4_CONTACT_LIMIT * dt / h_omega:.3g}, or method='event'")
        # a whole number of steps: t_end is rounded up to the step grid
        n_total = max(1, int(math.ceil((t_end - t0) / dt - 1e-9)))
        stride = 0 if events_only else (1 if dt_out is None else max(1, int(round(dt_out / dt))))
        done = 0
        while done < n_total:
            status, k, n_out, n_ev = ph.rk4_integrate(
                s, t0 + done * dt, n_total - done, dt, pa, locate_switch,
                stride, outs.buf, evs.buf, record_from)
            # keep the output grid aligned with multiples of stride from t0
            outs.keep(n_out)
            evs.keep(n_ev)
            done += k
            if evs.n > max_events:
                _raise_events(evs.n, t0 + done * dt, max_events, "rk4")
            if status not in (ph.DONE, ph.OUT_FULL, ph.EV_FULL):
                _raise_status(status, t0 + done * dt, "rk4")
            if status == ph.DONE:
                break
        n_steps, n_rej = n_total, 0
        t_final = t0 + n_total * dt
        ph.initial_mode(s, pa, mode)
        settings = dict(dt=dt, locate_switch=locate_switch, stride=stride)
    else:
        rtol = _check_positive("rtol", rtol)
        atol = _check_positive("atol", atol)
        h_max = _check_positive("h_max", h_max)
        budget = int(max_steps) if max_steps is not None else int(1e4 * (t_end - t0)) + 100000
        ph.initial_mode(s, pa, mode)
        t = t0
        h = 1e-3
        out_dt = 0.0 if (events_only or dt_out is None) else dt_out
        out_k = 0
        if out_dt > 0 and record_from > t0:
            out_k = int(math.ceil((record_from - t0) / out_dt - 1e-9))
        n_steps = n_rej = 0
        while True:
            status, t, n_acc, n_r, n_out, n_ev, h, out_k = ph.event_integrate(
                s, mode, t, t_end, pa, rtol, atol, h, h_max, t0, out_dt, out_k, outs.buf, evs.buf,
                record_from, ph.ALL_EVENTS, budget - n_steps - n_rej, -1)
            outs.keep(n_out)
            evs.keep(n_ev)
            if evs.n > max_events:
                _raise_events(evs.n, t, max_events, "event")
            n_steps += n_acc
            n_rej += n_r
            if status == ph.DONE:
                break
            if status not in (ph.OUT_FULL, ph.EV_FULL):
                _raise_status(status, t, "event")
        t_final = t_end
        settings = dict(rtol=rtol, atol=atol, h_max=h_max)
    wall = time.perf_counter() - wall0
    o = outs.array()
    settings["dt_out"] = None if events_only else dt_out
    return Trajectory(
        params=p, method=method, state0=state_start, t0=t0, t_end=t_final, transient=transient,
        t=o[:, 0], y=o[:, 1], ydot=o[:, 2], r=o[:, 3], rdot=o[:, 4], phi=o[:, 5],
        lit=o[:, 6].astype(bool), events=evs.array(), final_state=s, final_mode=mode.copy(),
        n_steps=n_steps, n_rejected=n_rej, wall_time=wall, settings=settings)
