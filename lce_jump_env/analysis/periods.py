"""Poincare sections and regimes of trajectories.

* **Poincare sections** -- :func:`poincare_section` returns the state at every event of one kind.
  The natural stroboscope is the maximum of the radius (``"r_max"``): the beating
  ``(r, rdot, phi)`` does not depend on the height, so its own period strobes the height
  dynamics once per beating cycle. Contact onsets and the apex-height sequence are the other
  sections.
* **Regimes** -- :func:`classify` decides from the section after a transient whether the
  jumping is periodic (period ``k`` beats, ``k <= 32``, within a stated tolerance), aperiodic
  ("chaotic"), at rest (the beating died) or bound to the substrate (beating without jumps).
* **Periods** -- :func:`detect_period` and :func:`detect_period_rows` (defined in
  :mod:`lce_jump_env.series`, which the plant model uses too).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import physics as ph
from ..series import detect_period, detect_period_rows

__all__ = [
    "PERIOD_TOL",
    "MAX_PERIOD",
    "detect_period",
    "detect_period_rows",
    "poincare_section",
    "apex_sequence",
    "Regime",
    "REGIME_KINDS",
    "classify",
    "classify_trajectory",
    "same_attractor",
]


#: Tolerance of the period detection on the Poincare section (absolute and relative, on y and
#: ydot). The event integrator at rtol = 1e-10 reproduces a stable orbit's section points far
#: better than this; chaotic sections never repeat to it for 4 k points in a row.
PERIOD_TOL = 1e-6
MAX_PERIOD = 32



# --------------------------------------------------------------------------------------------
# Poincare sections
# --------------------------------------------------------------------------------------------
def poincare_section(tr, kind: str = "r_max", t_from: float | None = None) -> np.ndarray:
    """States ``(t, y, ydot, r, rdot, phi)`` at every event of one kind after ``t_from``.

    ``kind="r_max"`` (default) is the stroboscope of the beating: one point per beating cycle.
    ``"contact_on"`` gives the impacts (there ``y = r``); ``"apex"`` the tops of the jumps.
    """
    rows = tr.event_states(kind)
    if t_from is not None:
        rows = rows[rows[:, 0] >= t_from]
    return rows


def apex_sequence(tr, t_from: float | None = None) -> np.ndarray:
    """The apex heights (jump heights) after ``t_from``, in order."""
    rows = tr.event_states("apex")
    if t_from is not None:
        rows = rows[rows[:, 0] >= t_from]
    return rows[:, 1].copy()


# --------------------------------------------------------------------------------------------
# Regimes
# --------------------------------------------------------------------------------------------
#: The regime kinds :func:`classify` returns.
REGIME_KINDS = ("periodic", "chaotic", "rest", "no_jump", "failed")


@dataclass(frozen=True)
class Regime:
    """The long-time regime of a run, decided on the ``r_max`` section after a transient.

    Attributes
    ----------
    kind : one of :data:`REGIME_KINDS`.
        ``"periodic"``: the section repeats with period ``period`` beats; ``"chaotic"``: it does
        not (no period ``<= max_period`` within the tolerance; this includes unfinished chaotic
        transients, which a longer run may resolve); ``"rest"``: the beating died (no light
        switch after the transient) and the balloon sits on the substrate; ``"no_jump"``: the
        balloon beats periodically but never leaves the substrate; ``"failed"``: the
        integration stopped (``note`` names the status) or left too few section points; a
        failed run is no attractor.
    period : beats per cycle (section points of the orbit), 0 unless periodic or no_jump.
    jumps : apexes per cycle (periodic), or apexes per beat averaged (chaotic).
    section : ``(k, 2)`` section points ``(y, ydot)`` of one cycle sorted by ``y`` (periodic),
        else the recorded tail.
    apex_heights : the ``jumps`` apex heights of one cycle in time order (periodic), else the
        recorded tail.
    cycle_time : duration of one cycle (periodic), else the mean beating period.
    tol : tolerance the period was decided with.
    """

    kind: str
    period: int = 0
    jumps: float = 0
    section: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    apex_heights: np.ndarray = field(default_factory=lambda: np.empty(0))
    cycle_time: float = float("nan")
    tol: float = PERIOD_TOL
    note: str = ""

    @property
    def label(self) -> str:
        """Short label: ``"P2 (2 jumps)"``, ``"chaotic"``, ``"rest"``, ..."""
        if self.kind == "periodic":
            j = int(self.jumps)
            return f"P{self.period} ({j} jump{'s' if j != 1 else ''})"
        if self.kind == "no_jump":
            return "no jump"
        return self.kind

    @property
    def distinct_heights(self) -> int:
        """Number of distinct apex heights of a periodic orbit (within 1e-4), else 0."""
        if self.kind != "periodic" or self.apex_heights.size == 0:
            return 0
        h = np.sort(self.apex_heights)
        return int(1 + np.sum(np.diff(h) > 1e-4 * max(1.0, float(h[-1]))))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary."""
        return dict(kind=self.kind, label=self.label, period=self.period, jumps=self.jumps,
                    distinct_heights=self.distinct_heights,
                    section=self.section.tolist() if self.kind == "periodic" else None,
                    apex_heights=self.apex_heights.tolist() if self.kind == "periodic" else None,
                    cycle_time=self.cycle_time, tol=self.tol, note=self.note)


def classify(section: np.ndarray, apex: np.ndarray, n_switches: int, *, tol: float = PERIOD_TOL,
             max_period: int = MAX_PERIOD, status: int = 0, keep: int = 400) -> Regime:
    """Classify a run from its events after the transient.

    Parameters
    ----------
    section : ``(n, 6)`` rows ``(t, y, ydot, r, rdot, phi)`` at the maxima of r.
    apex : ``(m, 2)`` rows ``(t, height)`` of the apexes (or ``(m, 6)`` event states).
    n_switches : number of light switches after the transient (0: the beating died).
    tol : absolute and relative tolerance of the period test on the section's ``(y, ydot)``.
    status : the integrator's status (``physics.DONE`` = 0 when it reached the end).
    keep : length of the tail kept for non-periodic runs.
    """
    section = np.asarray(section, dtype=float).reshape(-1, 6)
    apex = np.asarray(apex, dtype=float)
    apex = apex.reshape(-1, apex.shape[-1] if apex.ndim == 2 else 2)[:, :2]
    if status not in (ph.DONE, ph.EV_FULL):
        name = ph.STATUS_NAMES[status] if 0 <= status < len(ph.STATUS_NAMES) else str(status)
        if status == ph.MAX_STEPS and n_switches == 0:
            # the step budget ran out with the balloon sitting on the substrate
            return Regime("rest", note=f"integration stopped ({name}) after the beating died")
        # any other stop is no regime, whatever the run did before: a NaN start or a step-size
        # underflow at a non-physical stiffness has no light switch either, and is not "rest"
        return Regime("failed", note=f"integration stopped: {name}")
    if n_switches == 0:
        return Regime("rest", note="no light switch after the transient: the beating died")
    if section.shape[0] < 2 * 16 + 1:
        return Regime("failed", note=f"only {section.shape[0]} section points after the transient")
    yv = section[:, 1:3]
    k = detect_period_rows(yv, max_period=max_period, rtol=tol, atol=tol)
    t_sec = section[:, 0]
    if k is None:
        n_beats = section.shape[0] - 1
        t_span = t_sec[-1] - t_sec[0]
        n_ap = np.sum((apex[:, 0] >= t_sec[0]) & (apex[:, 0] < t_sec[-1]))
        return Regime("chaotic", period=0, jumps=float(n_ap) / max(n_beats, 1),
                      section=yv[-keep:].copy(), apex_heights=apex[-keep:, 1].copy(),
                      cycle_time=float(t_span / max(n_beats, 1)), tol=tol)
    t_a, t_b = t_sec[-1 - k], t_sec[-1]
    in_cycle = (apex[:, 0] > t_a) & (apex[:, 0] <= t_b)
    heights = apex[in_cycle, 1].copy()
    cyc = yv[-k:]
    cyc = cyc[np.argsort(cyc[:, 0])]
    kind = "periodic" if heights.size else "no_jump"
    return Regime(kind, period=k, jumps=int(heights.size), section=cyc.copy(),
                  apex_heights=heights, cycle_time=float(t_b - t_a), tol=tol)


def classify_trajectory(tr, t_from: float | None = None, **kw) -> Regime:
    """:func:`classify` on a :class:`~lce_jump_env.simulate.Trajectory` (events after ``t_from``,
    default its transient)."""
    t_from = tr.t0 + tr.transient if t_from is None else t_from
    sec = poincare_section(tr, "r_max", t_from)
    ap = poincare_section(tr, "apex", t_from)[:, :2]
    sw = tr.switch_times
    n_sw = int(np.sum(sw >= t_from))
    return classify(sec, ap, n_sw, **kw)


def same_attractor(a: Regime, b: Regime, tol: float = 1e-3) -> bool:
    """Whether two periodic regimes are the same orbit: same period and section points within
    ``tol``. Non-periodic regimes match when their kinds match."""
    if a.kind != b.kind:
        return False
    if a.kind not in ("periodic", "no_jump"):
        return True
    return (a.period == b.period and a.section.shape == b.section.shape
            and bool(np.all(np.abs(a.section - b.section) <= tol * (1 + np.abs(a.section)))))
