"""Adaptive planners for plants off the model: identify the plant from what it shows
(:mod:`.identify`), then hold the identified plant's own period-1 orbit.

- :class:`OnlineIdentifier`: identification and the identified orbit, run at chosen beats on
  what a batch of envs has shown;
- :class:`AdaptiveHold` holds the identified plant's orbit with the section LQR (optionally
  walking its reference by an integrator on the steady action toward the plant's orbit of zero
  action); :class:`AdaptiveFVI` runs fvi's lookahead on the identified model, aimed at the
  identified orbit (it captures the orbit from the chaos).

They are planners (they simulate copies of the plant, read through
``plant.snapshot(sensed=True)``: the sensed state and the nominal parameters). ``python -m
lce_jump_env.control.adaptive`` with ``--report``, ``--planners`` or ``--orbits`` measures what
``docs/identification.md`` reports.
"""

from __future__ import annotations

import argparse
from typing import Any, Sequence

import numpy as np

from lce_jump_env.params import PARAM_NAMES
from lce_jump_env.plant import BalloonBatch, plant_of

from .identify import (
    N_PARAMS,
    FixedPoint,
    Record,
    Snapshot,
    fixed_point,
    identify,
    record_beats,
    scaled_distance,
    sensed_snapshot,
    sensitivities,
    with_params,
)
from .lqr import dlqr
from .section import section_layout

__all__ = ["section_template", "SCHEDULE", "OnlineIdentifier", "AdaptiveHold", "AdaptiveFVI", "hold_template", "measure_identification", "PLANNER_NAMES", "make_planner", "measure_planners", "capture_ratios", "first_order_orbits", "first_order_beats", "main"]

# ----------------------------------------------------------------------------------------------
# the adaptive planner: identify, then hold the identified plant's own orbit
# ----------------------------------------------------------------------------------------------
def section_template(snap: Snapshot, config: Any, x: np.ndarray) -> dict[str, np.ndarray]:
    """Rows of ``snap`` set to the section states ``x`` (n, 4) with the modes of those states
    (lit while ``r > R_p``, in contact while ``y <= r``), as the env's kernel sets them at a
    start: a template for :func:`fixed_point` whatever the snapshot's own state was."""
    cols, zero = section_layout(config.decision, "identification")
    out = {k: np.array(v, copy=True) for k, v in snap.items()}
    out["S"][:, cols] = x
    out["S"][:, zero] = 0.0
    r_p = out["PB"][:, PARAM_NAMES.index("R_p")]
    out["M"][:, 0] = out["S"][:, 2] > r_p
    out["M"][:, 1] = out["S"][:, 0] <= out["S"][:, 2]
    return out


#: the beats at which the online identification runs (warm-started: cheap once it has settled)
SCHEDULE = (1, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 25, 30, 40)


class OnlineIdentifier:
    """The identification of every row of a batch from the beats seen so far: ``observe`` a
    sensed snapshot at each decision, ``record`` the action taken there; at the beats of
    ``schedule`` (the number of transitions seen) :func:`identify` runs on all of them
    (warm-started from the last estimate) and :func:`fixed_point` finds each identified
    plant's period-1 orbit at a = 0. ``x`` (n, 4), ``A``, ``B``: the orbit and its Jacobians
    (the nominal ones until an identified orbit is found); ``theta`` (n, 11) the estimate."""

    def __init__(self, config: Any, jitter: float, schedule: Sequence[int] = SCHEDULE,
                 iters: int = 3, noise: float | None = None):
        self.config, self.jitter = config, float(jitter)
        self.schedule = set(int(k) for k in schedule)
        self.iters, self.noise = int(iters), noise
        self.cols, _ = section_layout(config.decision, "identification")
        self.nom = config.plant.params.as_array()
        _, tpl, x0 = hold_template(config.decision)
        self.nominal = fixed_point(config, tpl, self.nom, x0)

    def reset(self, n: int) -> None:
        self.n = n
        self.theta = np.zeros((n, N_PARAMS))
        fp = self.nominal
        self.x = np.tile(fp.x, (n, 1))
        self.A, self.B = np.tile(fp.A, (n, 1, 1)), np.tile(fp.B, (n, 1))
        self.identified = np.zeros(n, bool)
        self.snaps: list[dict[str, np.ndarray]] = []
        self.actions: list[np.ndarray] = []
        #: (beats, theta) after each identification
        self.history: list[tuple[int, np.ndarray]] = []

    def observe(self, snap: dict[str, np.ndarray]) -> bool:
        """Take the sensed snapshot of the current decision; True if the estimate moved."""
        self.snaps.append(snap)
        N = len(self.actions)
        if N not in self.schedule or len(self.snaps) != N + 1:
            return False
        n = self.n
        order = (np.arange(N)[None, :] * n + np.arange(n)[:, None]).ravel()  # plant-major
        big = {k: np.concatenate([s[k] for s in self.snaps[:N]])[order] for k in snap}
        U = np.concatenate(self.actions)[order]
        Xn = np.concatenate([s["S"][:, self.cols] for s in self.snaps[1:]])[order]
        rec = Record(big, U, Xn, np.repeat(np.arange(n), N), np.tile(self.nom, (n, 1)),
                     self.config.sensor.obs_noise)
        ids = identify(self.config, rec, self.jitter, noise=self.noise, iters=self.iters,
                       theta0=self.theta)
        self.theta = np.array([i.theta for i in ids])
        tpl = section_template(snap, self.config, self.x)
        fp = fixed_point(self.config, tpl, self.nom * (1 + self.theta), self.x)
        # a Newton that failed or ran off to another orbit keeps the last one
        good = (fp.residual < 1e-8) & (scaled_distance(fp.x, self.nominal.x[0],
                                                       self.config) < 0.5)
        self.x[good], self.A[good], self.B[good] = fp.x[good], fp.A[good], fp.B[good]
        self.identified |= good
        self.history.append((N, self.theta.copy()))
        return True

    def record(self, a: np.ndarray) -> None:
        """The actions (n,) taken at the decision just observed (as the env receives them)."""
        self.actions.append(np.asarray(a, np.float64).reshape(self.n).copy())

    def orbit(self, rows: np.ndarray | None = None) -> FixedPoint:
        idx = slice(None) if rows is None else rows
        return FixedPoint(self.x[idx], self.A[idx], self.B[idx], np.zeros(len(self.x[idx])), 0.0)


class AdaptiveHold:
    """A planner (it steps copies of the env's plant): identify the plant online
    (:class:`OnlineIdentifier`) and hold the identified plant's own period-1 orbit with the
    section LQR of the identified model, ``a = -K (x - x_ref)``, while ``|K (x - x_ref)| <=
    window`` (else the nominal light: wait for the chaos to come near). ``schedule=()``: the
    nominal section LQR (no identification).

    ``horizon`` > 0: where the LQR's action leaves the band, the first action of the sequence
    of ``horizon`` beats over ``n_candidates`` levels whose end has the least LQR cost-to-go,
    on the identified model. ``refine`` (0: off) walks the reference toward the plant's orbit
    of zero action while holding: each beat where ``|a| < 0.5`` moves ``x_ref`` by ``refine``
    times the gap to ``x - v a``, the zero-action orbit as the identified model's fixed-point
    family ``x*(a) = x*(0) + v a`` (``v = (I - A)^-1 B``) places it. It sees the plant only
    as a planner does (sensed snapshots: the sensed state and the nominal parameters).

    For :func:`lce_jump_env.control.controllers.rollout`: ``attach(venv)``, ``reset(seeds)``,
    ``act_batch(obs, infos)``.
    """

    needs_simulator = True

    def __init__(self, jitter: float, schedule: Sequence[int] = SCHEDULE, iters: int = 3,
                 window: float = 1.0, refine: float = 0.0, noise: float | None = None,
                 q: float = 1.0, r: float = 1e-4, horizon: int = 0, n_candidates: int = 11):
        self.jitter, self.schedule, self.iters = float(jitter), tuple(schedule), int(iters)
        self.window, self.refine, self.noise = float(window), float(refine), noise
        self.q, self.r = float(q), float(r)
        self.horizon, self.cands = int(horizon), np.linspace(-1.0, 1.0, int(n_candidates))
        self.plant: BalloonBatch | None = None

    def attach(self, venv: Any) -> None:
        self.plant = plant_of(venv, "AdaptiveHold")
        st = self.plant.config
        if st.decision != "apex" or st.act_dim != 1:
            raise ValueError("AdaptiveHold acts on the apex section with one action: make the "
                             "env with decision='apex', control='intensity'")
        self.config, self.cols = st, section_layout(st.decision, "AdaptiveHold")[0]
        self.ident = OnlineIdentifier(st, self.jitter, self.schedule, self.iters, self.noise)

    def reset(self, seeds: Sequence[int]) -> None:
        if self.plant is None:
            raise RuntimeError("AdaptiveHold.attach(venv) must be called before reset")
        self.n = len(seeds)
        self.ident.reset(self.n)
        self._gains()
        self.x_ref = self.ident.x.copy()

    def _gains(self) -> None:
        fp = self.ident.orbit()
        self.K = fp.lqr_gain(self.q, self.r)
        self.P = np.stack([dlqr(A, B[:, None], self.q * np.eye(4), np.array([[self.r]]))[1]
                           for A, B in zip(fp.A, fp.B)])
        self.v = np.linalg.solve(np.eye(4) - fp.A, fp.B[:, :, None])[:, :, 0]

    def _lookahead(self, snap: Snapshot, rows: np.ndarray) -> np.ndarray:
        """The first action of the candidate sequence of ``horizon`` beats whose end is the
        nearest to the reference in the LQR's cost-to-go, on the identified model."""
        C, H, m = self.cands.size, self.horizon, rows.size
        s = with_params(snap, self.ident.nom * (1 + self.ident.theta[rows]), rows)
        sim = BalloonBatch(m, self.config)
        sim.restore(s, slice(None))
        for _ in range(H):
            sim = sim.clone(None, C)
            sim.step(np.tile(self.cands, sim.n // C)[:, None])
        X = sim.section_state(cols=self.cols).reshape(m, C ** H, 4)
        d = X - self.x_ref[rows][:, None, :]
        cost = np.einsum("mci,mij,mcj->mc", d, self.P[rows], d)
        cost[~np.isfinite(cost) | ~sim.ok.reshape(m, -1)] = np.inf
        return self.cands[np.argmin(cost, axis=1) // (C ** (H - 1))]

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        snap = sensed_snapshot(self.plant)
        x = snap["S"][:, self.cols].copy()
        if self.ident.observe(snap):
            self._gains()
            self.x_ref = self.ident.x.copy()
        if self.refine > 0 and self.ident.actions:
            u = -((x - self.x_ref) * self.K).sum(1)
            near = np.abs(u) < 0.5
            est = x - self.v * self.ident.actions[-1][:, None]
            self.x_ref[near] += self.refine * (est[near] - self.x_ref[near])
        u = -((x - self.x_ref) * self.K).sum(1)
        a = np.where(np.abs(u) <= self.window, np.clip(u, -1.0, 1.0), 0.0)
        far = np.abs(u) > 1.0
        if self.horizon > 0 and far.any():  # outside the LQR's band: look ahead
            a[far] = self._lookahead(snap, np.flatnonzero(far))
        a = a.astype(np.float32).astype(np.float64)  # what the env receives
        self.ident.record(a)
        return a[:, None]


class AdaptiveFVI:
    """fvi's one-step lookahead (:class:`~lce_jump_env.control.lookahead.FVIController`: the
    candidate actions simulated for one beat, the best ``r + gamma V``) on the identified
    model, aimed at the identified plant's orbit: the beat is simulated with the identified
    parameters (:class:`OnlineIdentifier`), the reward ``exp(-q)`` and the value's features
    are taken about the identified orbit (the fvi model's cost matrix ``P`` and value net,
    translated), and where the sensed ``q < hold_q`` the section LQR of the identified orbit
    (the fvi model's gain ``K``) acts. ``depth=2``: every pair of candidates over two beats,
    ``r(x_1) + gamma (r(x_2) + gamma V(x_2))`` (the value, learned on the nominal plant, counts
    one beat later). A planner; for :func:`~lce_jump_env.control.controllers.rollout`.
    """

    needs_simulator = True

    def __init__(self, fvi: Any, jitter: float, schedule: Sequence[int] = SCHEDULE,
                 iters: int = 3, noise: float | None = None, hold_q: float = 1.0,
                 depth: int = 1):
        self.fvi, self.jitter, self.schedule = fvi, float(jitter), tuple(schedule)
        self.iters, self.noise, self.hold_q = int(iters), noise, float(hold_q)
        if depth not in (1, 2):
            raise ValueError(f"AdaptiveFVI: depth must be 1 or 2, got {depth!r}")
        self.depth = int(depth)

    @classmethod
    def load(cls, folder: Any, jitter: float, **kw: Any) -> "AdaptiveFVI":
        from .lookahead import FVIController

        return cls(FVIController.load(folder), jitter, **kw)

    def attach(self, venv: Any) -> None:
        self.fvi.attach(venv)
        self.plant = self.fvi.core
        if not self.plant.config.sensor.observe_phi:
            raise ValueError("AdaptiveFVI needs phi observed (the identification reads it)")
        self.ident = OnlineIdentifier(self.plant.config, self.jitter, self.schedule,
                                      self.iters, self.noise)
        self.cols = self.ident.cols
        from .mlp import torch_layers

        self._layers = torch_layers(self.fvi.net)

    def reset(self, seeds: Sequence[int]) -> None:
        self.fvi.reset(seeds)
        self.ident.reset(len(seeds))

    def _reward_value(self, X: np.ndarray, xs: np.ndarray, value: bool) -> np.ndarray:
        """``r(X)`` (+ ``gamma V(X)``) of successors ``X`` (n, ..., 4) about the orbits ``xs``
        (n, 4); ``-inf`` where a beat failed (NaN)."""
        from .mlp import mlp_forward

        rew = self.fvi.rew
        shape = X.shape[:-1]
        d = (X.reshape(shape[0], -1, 4) - xs[:, None, :])
        q = np.einsum("nci,ij,ncj->nc", d, rew.P, d) / rew.rho
        out = np.exp(-q)
        if value:
            F = np.concatenate([d / rew.scale, np.log(q + 1e-6)[..., None] / 5.0], axis=-1)
            F = np.nan_to_num(F.reshape(-1, 5), nan=0.0).astype(np.float32)
            out = out + self.fvi.gamma * mlp_forward(F, self._layers).reshape(q.shape)
        out[~np.isfinite(q)] = -np.inf
        return out.reshape(shape)

    def _two_beats(self, model: dict[str, np.ndarray], xs: np.ndarray) -> np.ndarray:
        """``max_a2 r(x_1) + gamma (r(x_2) + gamma V(x_2))`` per first candidate (n, C)."""
        fv = self.fvi
        C, n = fv.cands.size, len(xs)
        sim = BalloonBatch(n, self.plant.config)
        sim.restore(model, slice(None))
        sim = sim.clone(None, C)
        sim.step(np.tile(fv.cands.astype(np.float64), n)[:, None])
        ok1 = sim.ok.reshape(n, C)
        X1 = sim.section_state(cols=self.cols).reshape(n, C, 4)
        sim = sim.clone(None, C)
        sim.step(np.tile(fv.cands.astype(np.float64), n * C)[:, None])
        ok2 = sim.ok.reshape(n, C, C)
        X2 = sim.section_state(cols=self.cols).reshape(n, C, C, 4)
        r1 = np.where(ok1, self._reward_value(X1, xs, value=False), -np.inf)
        v2 = np.where(ok2, self._reward_value(X2, xs, value=True), -np.inf)
        return r1 + fv.gamma * v2.max(axis=2)

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        fv, rew = self.fvi, self.fvi.rew
        snap = sensed_snapshot(self.plant)
        self.ident.observe(snap)
        theta, xs = self.ident.theta, self.ident.x
        model = with_params(snap, self.ident.nom * (1 + theta))
        if self.depth == 1:
            Xn, ok = fv.beat(model)
            Q = np.where(ok, self._reward_value(Xn, xs, value=True), -np.inf)
        else:
            Q = self._two_beats(model, xs)
        Q[~np.isfinite(Q)] = -np.inf
        a = fv.cands[np.argmax(Q, axis=1)].astype(np.float64)
        if self.hold_q > 0:
            x = snap["S"][:, self.cols]
            dx = x - xs
            near = np.einsum("ni,ij,nj->n", dx, rew.P, dx) / rew.rho < self.hold_q
            a = np.where(near, np.clip(-(dx * fv.K).sum(1), -1.0, 1.0), a)
        a = a.astype(np.float32).astype(np.float64)
        self.ident.record(a)
        return a[:, None]


# ----------------------------------------------------------------------------------------------
# measurements (python -m lce_jump_env.control.identify --report)
# ----------------------------------------------------------------------------------------------
def hold_template(decision: str = "apex") -> tuple[Any, dict[str, np.ndarray], np.ndarray]:
    """``(config, template, x0)``: the config of the hold env of ``decision``, a snapshot of
    its plant at its first section (the nominal orbit's, exactly) and its section state there
    (the start of Newton)."""
    import gymnasium as gym

    env = gym.make("LCEBalloonJumpHold-v0", decision=decision, start_noise=0.0)
    try:
        env.reset(seed=0)
        plant = plant_of(env, "hold_template")
        cols, _ = section_layout(decision, "hold_template")
        snap = plant.snapshot()
        return plant.config, snap, snap["S"][0, cols].copy()
    finally:
        env.close()


def measure_identification(jitter: float, noise: float, beats: Sequence[int], n_plants: int = 16,
                           seed: int = 50000, explore: float = 0.0,
                           env_id: str = "LCEBalloonJumpCycle-v0") -> list[dict[str, Any]]:
    """Identify ``n_plants`` plants of ``param_jitter = jitter`` (seeds ``seed..``) from the
    first ``n`` beats of their chaos (actions ``U(-explore, explore)``, sensor noise ``noise``)
    for each ``n`` of ``beats``; one dict per plant and ``n``: the distance (scaled) of the
    identified plant's and of the nominal model's period-1 fixed point from the true plant's,
    the RMS scaled one-beat residuals, the identified combinations and the error of ``theta``."""
    config, tpl, x0 = hold_template()
    kw = {"decision": "apex", "param_jitter": jitter, "obs_noise": noise}
    rec = record_beats(env_id, seed, n_plants, max(beats), kw, explore=explore)
    nom = config.plant.params.as_array()
    true_th = rec.true_params / nom - 1.0
    fp_true = fixed_point(config, tpl, rec.true_params, x0)
    fp_nom = fixed_point(config, tpl, nom, x0)
    # a plant that beats (its coating opens: phi > 0 at some apex) shows the light's
    # parameters; one that rests in the dark (some at +-2 %, more at +-5 %) does not
    phi = rec.snap["S"][:, 4]
    beating = np.array([phi[rec.group == g].max() > 1e-3 for g in range(n_plants)])
    out = []
    for n in beats:
        ids = identify(config, rec.first(n), jitter, noise=noise)
        th = np.array([i.theta for i in ids])
        fp_id = fixed_point(config, tpl, nom * (1.0 + th), x0)
        d_id = scaled_distance(fp_id.x, fp_true.x, config)
        d_nom = scaled_distance(fp_nom.x, fp_true.x, config)
        for g, idn in enumerate(ids):
            found = bool(fp_true.residual[g] < 1e-9)
            out.append({"jitter": jitter, "noise": noise, "explore": explore, "beats": n,
                        "seed": seed + g, "orbit_found": found, "beating": bool(beating[g]),
                        "dist_identified": float(d_id[g]) if found else np.nan,
                        "dist_nominal": float(d_nom[g]) if found else np.nan,
                        "rms_nominal": idn.rms_nominal, "rms_fit": idn.rms_fit,
                        "n_identified": idn.n_identified, "n_used": idn.n_used,
                        "theta_err": float(np.abs(idn.theta - true_th[g]).max())})
    return out


def _summary(rows: list[dict[str, Any]], tol: float = 3e-3) -> str:
    """A markdown table of :func:`measure_identification`'s rows, one line per setting."""
    keys = sorted({(r["jitter"], r["noise"], r["explore"], r["beats"]) for r in rows})
    lines = ["| jitter | noise | explore | beats | plants (orbit found) | fixed point off, "
             "identified: median / max | within 3e-3 | beating plants: median / max, within "
             "3e-3 | nominal: median / max | one-beat RMS nominal -> identified (median) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for k in keys:
        rs = [r for r in rows if (r["jitter"], r["noise"], r["explore"], r["beats"]) == k]
        f = [r for r in rs if r["orbit_found"]]
        d = np.array([r["dist_identified"] for r in f])
        dn = np.array([r["dist_nominal"] for r in f])
        db = np.array([r["dist_identified"] for r in f if r["beating"]])
        r0 = np.median([r["rms_nominal"] for r in rs])
        r1 = np.median([r["rms_fit"] for r in rs])
        lines.append(f"| {k[0]:g} | {k[1]:g} | {k[2]:g} | {k[3]} | {len(rs)} ({len(f)}) | "
                     f"{np.median(d):.1e} / {d.max():.1e} | {(d <= tol).sum()}/{len(f)} | "
                     f"{np.median(db):.1e} / {db.max():.1e}, {(db <= tol).sum()}/{db.size} | "
                     f"{np.median(dn):.3f} / {dn.max():.3f} | {r0:.1e} -> {r1:.1e} |")
    return "\n".join(lines)


#: the controllers :func:`measure_planners` compares, by name
PLANNER_NAMES = ("constant_0", "nominal_lqr", "adaptive_lqr", "fvi_lqr", "adaptive_fvi",
                 "adaptive_fvi2", "oracle_lqr", "oracle_lqr2")


class _OracleHold(AdaptiveHold):
    """The section LQR about the true plant's orbit, with its true gain (``horizon``: the
    lookahead on the true plant): it reads the plant's parameters, so it is a measurement of
    what knowing the plant exactly buys, not a controller."""

    def reset(self, seeds: Sequence[int]) -> None:
        super().reset(seeds)
        true = self.plant.PB.copy()
        self.ident.theta = true / self.ident.nom - 1.0
        tpl = section_template(sensed_snapshot(self.plant), self.config, self.ident.x)
        fp = fixed_point(self.config, tpl, true, self.ident.x)
        self.ident.x, self.ident.A, self.ident.B = fp.x, fp.A, fp.B
        self._gains()
        self.x_ref = fp.x.copy()


def make_planner(name: str, jitter: float, noise: float | None = None) -> Any:
    """A controller of :data:`PLANNER_NAMES` for :func:`measure_planners` (the fvi ones on the
    shipped ``fvi_period1_apex`` model)."""
    from pathlib import Path

    from .lookahead import FVIController

    fvi = Path(__file__).resolve().parent.parent / "models" / "fvi_period1_apex"
    if name == "constant_0":
        return AdaptiveHold(jitter, schedule=(), window=0.0)
    if name == "nominal_lqr":
        return AdaptiveHold(jitter, schedule=())
    if name == "adaptive_lqr":
        return AdaptiveHold(jitter, noise=noise)
    if name == "fvi_lqr":
        return FVIController.load(fvi, hold_q=1.0)
    if name == "oracle_lqr":
        return _OracleHold(jitter, schedule=(), window=np.inf)
    if name == "oracle_lqr2":
        return _OracleHold(jitter, schedule=(), window=np.inf, horizon=2)
    if name == "adaptive_fvi":
        return AdaptiveFVI.load(fvi, jitter, noise=noise)
    if name == "adaptive_fvi2":
        return AdaptiveFVI.load(fvi, jitter, noise=noise, depth=2)
    raise ValueError(f"unknown planner {name!r}; expected one of {PLANNER_NAMES}")


def measure_planners(env_id: str, jitter: float, names: Sequence[str], seed: int = 50000,
                     n: int = 32, noise: float = 0.0, prior: float | None = None
                     ) -> dict[str, np.ndarray]:
    """The success (``is_success`` at the end of the episode) of each controller of ``names``
    on ``n`` episodes (seeds ``seed..``, the same plants for every controller) of ``env_id``
    with ``decision="apex"``, ``param_jitter=jitter`` and sensor noise ``noise``; the
    identification assumes the jitter ``prior`` (default ``jitter``)."""
    from .controllers import rollout

    kw = {"decision": "apex", "param_jitter": jitter, "obs_noise": noise}
    out = {}
    for name in names:
        ctrl = make_planner(name, jitter if prior is None else prior, noise or None)
        eps = rollout(env_id, ctrl, seed, n, kw)
        out[name] = np.array([bool(e.success) for e in eps])
    return out


def capture_ratios(env_id: str = "LCEBalloonJumpHold-v0", jitter: float = 0.02,
                   seed: int = 50000, n: int = 32) -> np.ndarray:
    """For ``n`` episodes' plants (seeds ``seed..``, ``decision="apex"``): the start's
    coordinate ``xi`` along the unstable mode of the plant's own orbit (left eigenvector ``w``
    of ``A``, multiplier ``lambda``) over the radius ``|w . B| / (|lambda| - 1)`` from which
    ``|a| <= 1`` can bring that mode back in the linearised map; above 1 no control in the band
    captures the orbit directly (it must be reached through the chaos)."""
    import gymnasium as gym

    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        decision="apex", param_jitter=jitter)
    try:
        venv.reset(seed=seed)
        plant = plant_of(venv, "capture_ratios")
        config, tpl, x0 = hold_template()
        fp = fixed_point(config, tpl, plant.PB.copy(), x0)
        x = plant.section_state(cols=section_layout("apex")[0])
    finally:
        venv.close()
    out = np.full(n, np.nan)
    for g in range(n):
        lam, W = np.linalg.eig(fp.A[g].T)
        k = int(np.argmax(np.abs(lam)))
        w, m = np.real(W[:, k]), float(np.real(lam[k]))
        if fp.residual[g] < 1e-9:
            out[g] = abs(w @ (x[g] - fp.x[g])) / (abs(w @ fp.B[g]) / (abs(m) - 1.0))
    return out


def first_order_orbits(jitter: float, seed: int = 50000, n: int = 32) -> np.ndarray:
    """The distance (scaled) of the first-order orbit ``x*_nom + (I - A)^-1 J_theta theta``
    (the true ``theta``) from the true orbit, for ``n`` plants of the chaos env: how well a
    table storing ``J_theta`` at the nominal orbit would place a plant's orbit."""
    import gymnasium as gym

    config, tpl, x0 = hold_template()
    nom = config.plant.params.as_array()
    fpn = fixed_point(config, tpl, nom, x0)
    sens = sensitivities(config, tpl, np.zeros(1), nom, X=fpn.x)
    M = np.linalg.solve(np.eye(4) - fpn.A[0], sens.Jtheta[0])
    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=n,
                        vectorization_mode="vector_entry_point", decision="apex",
                        param_jitter=jitter)
    try:
        venv.reset(seed=seed)
        true = plant_of(venv, "first_order_orbits").PB.copy()
    finally:
        venv.close()
    fp = fixed_point(config, tpl, true, x0)
    d = scaled_distance(fpn.x[0] + (true / nom - 1) @ M.T, fp.x, config)
    return np.where(fp.residual < 1e-9, d, np.nan)


def first_order_beats(jitter: float, seed: int = 50000, n: int = 16, beats: int = 30
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The scaled one-beat errors of the nominal model and of its first-order correction
    ``f + J_theta theta`` (the true ``theta``, ``J_theta`` at the nominal parameters) on the
    chaos of ``n`` plants: how far a table storing ``J_theta`` carries a plant's beat."""
    config, _, _ = hold_template()
    nom = config.plant.params.as_array()
    rec = record_beats("LCEBalloonJumpCycle-v0", seed, n, beats,
                       {"decision": "apex", "param_jitter": jitter})
    sens = sensitivities(config, rec.snap, rec.actions, nom)
    lin = sens.predict(dtheta=(rec.true_params / nom - 1.0)[rec.group])
    ok = sens.ok
    return (scaled_distance(sens.f, rec.X_next, config)[ok],
            scaled_distance(lin, rec.X_next, config)[ok])


def main(argv: Sequence[str] | None = None) -> None:
    """``--report``: measure the identification (the table of ``docs/identification.md``)."""
    import json

    ap = argparse.ArgumentParser(prog="python -m lce_jump_env.control.adaptive")
    ap.add_argument("--report", action="store_true", help="measure the identification")
    ap.add_argument("--plants", type=int, default=16)
    ap.add_argument("--jitter", type=float, nargs="+", default=[0.02, 0.05])
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 1e-4, 1e-3])
    ap.add_argument("--explore", type=float, nargs="+", default=[0.0])
    ap.add_argument("--beats", type=int, nargs="+", default=[30, 60, 100])
    ap.add_argument("--json", help="write the per-plant rows to this file")
    ap.add_argument("--planners", nargs="*", choices=PLANNER_NAMES,
                    help="measure these controllers instead (success on --episodes seeds)")
    ap.add_argument("--env", default="LCEBalloonJumpCycle-v0")
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--prior", type=float, help="the jitter the identification assumes "
                    "(default: the plant's --jitter; e.g. 0.02 on a nominal plant, --jitter 0)")
    ap.add_argument("--orbits", action="store_true",
                    help="the hold env's capture ratios and the first-order orbits")
    args = ap.parse_args(argv)
    if args.orbits:
        c = capture_ratios(n=args.episodes)
        print(f"hold env (+-2 %): start / capture radius median {np.nanmedian(c):.2f}, "
              f"within the radius {(c < 1).sum()}/{np.isfinite(c).sum()}")
        for jit in args.jitter:
            d = first_order_orbits(jit, n=args.episodes)
            print(f"first-order orbit at +-{jit:g}: median {np.nanmedian(d):.1e}, max "
                  f"{np.nanmax(d):.1e}, within 3e-3 {(d < 3e-3).sum()}/{np.isfinite(d).sum()}")
            e0, e1 = first_order_beats(jit)
            print(f"one beat at +-{jit:g}: nominal model off {np.median(e0):.1e} (median), "
                  f"with J_theta theta {np.median(e1):.1e}; 90th percentiles "
                  f"{np.percentile(e0, 90):.1e}, {np.percentile(e1, 90):.1e}")
        return
    if args.planners:
        for jit in args.jitter:
            for nz in args.noise:
                res = measure_planners(args.env, jit, args.planners, n=args.episodes, noise=nz,
                                       prior=args.prior)
                for name, s in res.items():
                    print(f"| {args.env} | {jit:g} | {nz:g} | {name} | {int(s.sum())}/{s.size} "
                          f"| {''.join(map(str, s.astype(int)))} |", flush=True)
        return
    if not args.report:
        ap.print_help()
        return
    rows: list[dict[str, Any]] = []
    for jit in args.jitter:
        for nz in args.noise:
            for ex in args.explore:
                rows += measure_identification(jit, nz, args.beats, args.plants, explore=ex)
                print(_summary([r for r in rows if (r["jitter"], r["noise"], r["explore"])
                                == (jit, nz, ex)]), flush=True)
    print(_summary(rows))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
