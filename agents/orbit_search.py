"""Period-1 jumping orbits at a constant intensity: Newton search on the stroboscopic map.

    python -m agents.orbit_search [--I 0.46 0.49 0.51 0.53 0.56] [--max-beats 4]

The beating ``(r, rdot, phi)`` does not depend on the height (:mod:`lce_jump_env.physics`), so
at a constant intensity it runs on its own limit cycle and the state at each maximum of ``r`` is
``(y, ydot)`` plus a fixed beating state. The map ``F_m`` from one such section point to the one
``m`` maxima later is two-dimensional; a fixed point of ``F_m`` whose flight maxima (apexes) all
reach the same height is *period-1 jumping*: ``|h_n - h_(n-1)| = 0``, what the ``periodic`` task
with ``k = 1`` asks for, with one jump every ``m / n_apex`` beats.

The search starts Newton's method (finite-difference Jacobian) from the closest returns of a
long uncontrolled run (orbits embedded in the attractor) and from a coarse grid of ``(y, ydot)``
(orbits off it). An orbit's Floquet multipliers are the eigenvalues of the Jacobian of ``F_m``
at its fixed point: it is stable when all have modulus < 1.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass

import numpy as np

from lce_jump_env import simulate
from lce_jump_env.params import BalloonParams

__all__ = ["Orbit", "beating_section", "section_map", "newton_orbit", "search", "period1",
           "env_check", "ogy_reach", "NOMINAL_I", "BAND"]

#: the periodic task's nominal intensity and band: ``I = NOMINAL_I + BAND * a``
NOMINAL_I, BAND = 0.51, 0.05
RTOL = 1e-10
_FD = 1e-6


@dataclass(frozen=True)
class Orbit:
    """A fixed point of ``F_m``: section state ``x = (y, ydot)``, the apex heights of one period,
    the Floquet multipliers."""

    I: float
    m: int
    x: tuple[float, float]
    apexes: tuple[float, ...]
    multipliers: tuple[complex, ...]

    @property
    def stable(self) -> bool:
        return max(abs(z) for z in self.multipliers) < 1.0

    @property
    def is_period1(self) -> bool:
        """Every apex of the period at the same height (to 1e-6)."""
        return len(self.apexes) > 0 and max(self.apexes) - min(self.apexes) < 1e-6


def beating_section(I: float) -> tuple[BalloonParams, np.ndarray]:
    """The parameters and the state ``(t, y, ydot, r, rdot, phi)`` at a maximum of ``r`` on the
    beating limit cycle (after 400 time units from the default start)."""
    p = BalloonParams(I=I)
    tr = simulate(p, 400.0, events_only=True, rtol=RTOL, atol=RTOL)
    return p, tr.event_states("r_max")[-1]


def section_map(p: BalloonParams, base: np.ndarray, x: np.ndarray, m: int
                ) -> tuple[np.ndarray | None, np.ndarray]:
    """``F_m(x)`` and the apex heights on the way; ``None`` if fewer than ``m`` maxima follow."""
    t0 = float(base[0])
    s0 = np.array([x[0], x[1], base[3], 0.0, base[5]])
    tr = simulate(p, t0 + 3.9 * m + 1.0, t0=t0, state0=s0, events_only=True, rtol=RTOL, atol=RTOL)
    ev = tr.event_states("r_max")
    ev = ev[ev[:, 0] > t0 + 0.5]  # the start itself is a maximum
    if ev.shape[0] < m:
        return None, np.zeros(0)
    tm = ev[m - 1, 0]
    ap = tr.event_states("apex")
    return ev[m - 1, 1:3].copy(), ap[(ap[:, 0] > t0) & (ap[:, 0] <= tm), 1]


def _jacobian(p, base, x, fx, m) -> np.ndarray | None:
    J = np.zeros((2, 2))
    for j in range(2):
        d = np.zeros(2)
        d[j] = _FD
        fd, _ = section_map(p, base, x + d, m)
        if fd is None:
            return None
        J[:, j] = (fd - fx) / _FD
    return J


def newton_orbit(I: float, x0, m: int, p=None, base=None, n_iter: int = 30) -> Orbit | None:
    """Newton's method for ``F_m(x) = x`` from ``x0``; ``None`` when it does not converge."""
    if p is None:
        p, base = beating_section(I)
    x = np.asarray(x0, float).copy()
    for _ in range(n_iter):
        fx, _ = section_map(p, base, x, m)
        if fx is None:
            return None
        r = fx - x
        if np.linalg.norm(r) < 1e-9:
            break
        J = _jacobian(p, base, x, fx, m)
        if J is None:
            return None
        try:
            dx = np.linalg.solve(J - np.eye(2), -r)
        except np.linalg.LinAlgError:
            return None
        n = np.linalg.norm(dx)
        x = x + (dx if n <= 1.0 else dx / n)
        if not (base[3] - 0.2 < x[0] < 40.0):
            return None
    fx, ap = section_map(p, base, x, m)
    if fx is None or np.linalg.norm(fx - x) > 1e-7:
        return None
    J = _jacobian(p, base, x, fx, m)
    if J is None:
        return None
    return Orbit(I=float(I), m=int(m), x=(float(x[0]), float(x[1])),
                 apexes=tuple(float(h) for h in ap),
                 multipliers=tuple(complex(z) for z in np.linalg.eigvals(J)))


def search(I: float, max_beats: int = 4, n_close: int = 25, t_run: float = 3000.0) -> list[Orbit]:
    """Every orbit of ``F_1 .. F_max_beats`` found from the starts (one per orbit: a repeat of a
    shorter orbit or another phase of one already found is dropped)."""
    p, base = beating_section(I)
    tr = simulate(p, t_run, events_only=True, transient=200.0, rtol=RTOL, atol=RTOL)
    X = tr.event_states("r_max")[:, 1:3]
    gy, gv = np.meshgrid(np.linspace(base[3] - 0.05, 10.0, 14), np.linspace(-5.0, 5.0, 11))
    grid = np.c_[gy.ravel(), gv.ravel()]
    found: list[Orbit] = []
    for m in range(1, max_beats + 1):
        close = X[np.argsort(np.linalg.norm(X[m:] - X[:-m], axis=1))[:n_close]]
        for x0 in np.vstack([close, grid]):
            fx, _ = section_map(p, base, x0, m)
            if fx is None or np.linalg.norm(fx - x0) > 2.0:
                continue
            o = newton_orbit(I, x0, m, p, base)
            if o is None or _known(o, found, p, base):
                continue
            found.append(o)
    return found


def _known(o: Orbit, found: list[Orbit], p, base) -> bool:
    for f in found:
        if f.m == o.m and sorted(np.round(f.apexes, 6)) == sorted(np.round(o.apexes, 6)):
            return True  # another phase of the same orbit
        if o.m % f.m == 0 and np.allclose(o.x, f.x, atol=1e-6):
            return True  # a shorter orbit repeated
    # a repeat of a shorter orbit not in the list: F_d(x) = x for a divisor d of m
    for d in range(1, o.m):
        if o.m % d == 0:
            fx, _ = section_map(p, base, np.array(o.x), d)
            if fx is not None and np.linalg.norm(fx - np.array(o.x)) < 1e-6:
                return True
    return False


def period1(orbits: list[Orbit]) -> list[Orbit]:
    """The period-1 jumping orbits, one per apex height."""
    out: list[Orbit] = []
    for o in sorted((o for o in orbits if o.is_period1), key=lambda o: (o.m, o.apexes[0])):
        if not any(abs(o.apexes[0] - q.apexes[0]) < 1e-5 for q in out):
            out.append(o)
    return out


def env_check(o: Orbit, env_id: str = "LCEBalloonJump-v0") -> tuple[bool, float]:
    """Start the env on the orbit (its section state, no warm-up) and hold the constant action of
    its intensity for one episode: ``(info["is_success"], max |h_n - h_(n-1)| over the last 10)``."""
    import gymnasium as gym

    import lce_jump_env  # noqa: F401 - registers the envs

    p, base = beating_section(o.I)
    a = (o.I - NOMINAL_I) / BAND
    env = gym.make(env_id)
    env.reset(seed=0, options={"state": [o.x[0], o.x[1], base[3], 0.0, base[5]], "warmup": 0.0})
    h: list[float] = []
    info: dict = {}
    for _ in range(env.spec.max_episode_steps):
        _, _, term, trunc, info = env.step(np.array([a], np.float32))
        if "apex_height" in info:
            h.append(info["apex_height"])
        if term or trunc:
            break
    env.close()
    err = float(np.abs(np.diff(h[-11:])).max()) if len(h) > 11 else math.nan
    return bool(info.get("is_success", False)), err


def _cycle_map(s4: np.ndarray, I: float) -> np.ndarray:
    """Full section map ``(y, ydot, r, phi) -> the same at the next maximum of r`` at intensity ``I``."""
    st = np.array([s4[0], s4[1], s4[2], 0.0, s4[3]])
    tr = simulate(BalloonParams(I=I), 12.0, state0=st, events_only=True, rtol=RTOL, atol=RTOL)
    ev = tr.event_states("r_max")
    e = ev[ev[:, 0] > 0.5][0]
    return np.array([e[1], e[2], e[3], e[5]])


def ogy_reach(o: Orbit, seeds: int = 20, seed: int = 20_000) -> dict[str, float]:
    """How close the uncontrolled chaos must come to an unstable orbit ``o`` of ``F_1 .. F_m``
    for the band to catch it with one-cycle OGY control, and how close it comes.

    The section map with the intensity held over a beating cycle (the ``decision="cycle"``
    action) is linearised at the orbit in ``(y, ydot, r, phi)``: ``dx' = A dx + B dI``. With
    ``lambda_u`` the unstable multiplier of ``A^m`` (the orbit's m beats) and ``w`` its left
    eigenvector, the unstable coordinate is ``xi = w . dx``; over one period the largest allowed
    control ``|dI| = BAND`` in each of its cycles moves it by at most ``G = sum_j |w . B_j| BAND``
    (``B_j`` cycle ``j``'s control carried to the period's end), and ``xi`` grows by
    ``lambda_u`` per period, so no bounded control, over any number of periods, brings back a
    ``|xi| > reach = G / (|lambda_u| - 1)`` (linear estimate; the one-period deadbeat OGY of
    Ott, Grebogi and Yorke needs ``|xi| <= G / |lambda_u|``). ``closest`` is the smallest
    ``|xi|`` over the section points of ``seeds``
    uncontrolled episodes of ``LCEBalloonJumpCycle-v0`` that lie within 0.1 of the orbit in
    ``(y, ydot)``, on any of its ``m`` section states.
    """
    import gymnasium as gym

    import lce_jump_env  # noqa: F401 - registers the envs

    p, base = beating_section(o.I)
    x = np.array([o.x[0], o.x[1], base[3], base[5]])
    x0, A, Bs = x.copy(), np.eye(4), []
    for _ in range(o.m):  # chain the one-cycle linearisations over the orbit's m beats
        f0 = _cycle_map(x, o.I)
        Aj = np.column_stack([(_cycle_map(x + _FD * e, o.I) - f0) / _FD for e in np.eye(4)])
        Bj = (_cycle_map(x, o.I + _FD) - f0) / _FD
        Bs = [Aj @ b for b in Bs] + [Bj]  # each cycle's control, carried to the period's end
        A = Aj @ A
        x = f0
    lam, W = np.linalg.eig(A.T)  # left eigenvectors of A
    i = int(np.argmax(np.abs(lam)))
    lu, w = float(abs(lam[i])), W[:, i].real
    reach = sum(abs(float(w @ b)) for b in Bs) * BAND / (lu - 1.0)
    env = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=seeds, vectorization_mode="vector_entry_point")
    from lce_jump_env.plant import OBS_CENTER, OBS_SCALE

    obs, _ = env.reset(seed=seed)
    closest, n_pts = math.inf, 0
    for _ in range(env.spec.max_episode_steps if env.spec else 120):
        raw = obs[:, :5].astype(float) * OBS_SCALE[:5] + OBS_CENTER[:5]
        X = raw[:, [0, 1, 2, 4]]
        n_pts += X.shape[0]
        d = X - x0  # xi is defined at the section state the linearisation starts from
        near = np.abs(d[:, :2]).max(axis=1) < 0.1
        if near.any():
            closest = min(closest, float(np.abs(d[near] @ w).min()))
        obs, *_ = env.step(np.zeros((seeds, 1), np.float32))
    env.close()
    return {"lambda_u": lu, "reach": reach, "closest": closest, "n_points": n_pts}


def table(intensities, max_beats: int = 4, check: bool = True, reach: bool = True) -> list[str]:
    """Markdown rows: the period-1 jumping orbits at each intensity."""
    lines = ["| I (action a) | apex height | beats per jump | max abs Floquet multiplier | stable | "
             "env, constant a from the orbit: is_success (max return error) |",
             "|---|---|---|---|---|---|"]
    reach_rows = []
    for I in intensities:
        orbs = period1(search(I, max_beats))
        a = (I - NOMINAL_I) / BAND
        if not orbs:
            lines.append(f"| {I:.2f} ({a:+.1f}) | none found | | | | |")
        for o in orbs:
            lam = max(abs(z) for z in o.multipliers)
            chk = ""
            if check and o.stable:
                ok, err = env_check(o)
                chk = f"{ok} ({err:.1e})"
            lines.append(f"| {I:.2f} ({a:+.1f}) | {o.apexes[0]:.4f} | {o.m // len(o.apexes)} | "
                         f"{lam:.3f} | {'yes' if o.stable else 'no'} | {chk} |")
            if reach and abs(I - NOMINAL_I) < 1e-9 and not o.stable:
                r = ogy_reach(o)
                reach_rows.append(f"| {o.apexes[0]:.4f} | {o.m} | {r['lambda_u']:.3f} | "
                                  f"{r['reach']:.4f} | {r['closest']:.4f} | {r['n_points']} |")
    if reach_rows:
        lines += ["", f"Can the band (|dI| <= {BAND}) catch the unstable period-1 orbits of "
                  f"I = {NOMINAL_I} from the uncontrolled chaos? (`ogy_reach`: the largest distance "
                  "|xi| along the unstable direction any bounded control can bring back, against "
                  "the closest approach of 20 uncontrolled `LCEBalloonJumpCycle-v0` episodes, "
                  "seeds 20000 .., among their section points within 0.1 of the orbit in (y, "
                  "ydot); inf: none came that close.)", "",
                  "| apex height | beats | unstable multiplier | reach | closest approach | "
                  "section points |", "|---|---|---|---|---|---|"] + reach_rows
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.orbit_search", description=__doc__.split("\n")[0])
    ap.add_argument("--I", nargs="+", type=float, default=[0.46, 0.49, 0.51, 0.53, 0.56])
    ap.add_argument("--max-beats", type=int, default=4)
    args = ap.parse_args(argv)
    print("\n".join(table(args.I, args.max_beats)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
