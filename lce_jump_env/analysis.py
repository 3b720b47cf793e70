"""Analysis of trajectories: Poincare sections, regimes, chaos measures and the energy balance.

Everything here works on :class:`~lce_jump_env.simulate.Trajectory` objects or on plain arrays
and needs no RL library.

* **Poincare sections** -- :func:`poincare_section` returns the state at every event of one kind.
  The natural stroboscope is the maximum of the radius (``"r_max"``): the beating
  ``(r, rdot, phi)`` does not depend on the height, so its own period strobes the height
  dynamics once per beating cycle. Contact onsets and the apex-height sequence are the other
  sections.
* **Regimes** -- :func:`classify` decides from the section after a transient whether the
  jumping is periodic (period ``k`` beats, ``k <= 32``, within a stated tolerance), aperiodic
  ("chaotic"), at rest (the beating died) or bound to the substrate (beating without jumps).
* **Chaos measures** -- :func:`conditional_lyapunov` (the largest Lyapunov exponent of the
  height subsystem driven by the same beating, by the two-trajectory method with
  renormalisation), :func:`lyapunov_map` (the same method for maps, for validation) and
  :func:`zero_one_test` (Gottwald-Melbourne).
* **Energy** -- :func:`work_balance` and :func:`cycle_work`: the work of the Hertz contact force
  and of the air damping over a time window or over one cycle of a periodic orbit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from . import physics as ph
from .params import BalloonParams, as_params, as_state, equilibrium_radius

__all__ = [
    "detect_period",
    "detect_period_rows",
    "poincare_section",
    "apex_sequence",
    "Regime",
    "REGIME_KINDS",
    "classify",
    "classify_trajectory",
    "same_attractor",
    "zero_one_test",
    "lyapunov_map",
    "LyapunovResult",
    "conditional_lyapunov",
    "conditional_lyapunov_batch",
    "hertz_force",
    "WorkBalance",
    "work_from_samples",
    "work_balance",
    "cycle_work",
    "window_work_series",
    "orbit_window_work",
    "lit_equilibrium_radius",
]

#: Tolerance of the period detection on the Poincare section (absolute and relative, on y and
#: ydot). The event integrator at rtol = 1e-10 reproduces a stable orbit's section points far
#: better than this; chaotic sections never repeat to it for 4 k points in a row.
PERIOD_TOL = 1e-6
MAX_PERIOD = 32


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
    from .physics import lyapunov_pairs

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
    from .simulate import simulate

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
    from .simulate import simulate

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
    from .simulate import simulate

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
