"""Model-predictive targeting: a classical controller that plans on copies of the env itself.

``MPCController`` is the benchmark's model-based reference. Before each of its decisions it
copies the exact state of every env of the batch (state, modes, step proposal, apex history,
counters) into ``n_candidates`` rows of a private :class:`lce_jump_env.plant.BalloonBatch`, runs the
cross-entropy method (CEM) over piecewise-constant action sequences (``horizon`` blocks of
``hold`` decisions each, then ``tail`` decisions holding the last block) on those copies, and
applies the first block of the best sequence found. The model is exact: it is the env's own
numba kernel, so the controller says how far *perfect* knowledge of the dynamics gets within
the action band. It is a planner, not a feedback law: about
``iters * n_candidates * (horizon * hold + tail)`` simulated decisions per applied block.

The score of a candidate is its summed env reward (the task as the agent sees it) plus, for
targeting, two terms on the apex heights ``h`` it produced:
``w_target * sum exp(-|h - h_target| / sigma_target)`` pulls the jumping toward a chosen
periodic orbit (for ``periodic`` with k = 1: :data:`PERIODIC_TARGET`, the period-1 orbit of
one jump per beat, ``h = 2.505``; see ``python -m agents.orbit_search``), and ``w_pair * sum exp(-|h_n - h_(n-k)| / sigma_pair)``
rewards returns that already repeat within about the success tolerance. This is the
"targeting" of Shinbrot, Ott, Grebogi & Yorke (1990) done by search instead of by hand: use
the chaos to reach the neighbourhood of an unstable orbit, then keep the jumping on it.

The light search (``light_candidates > 0``; off by default) is the warm start taken further:
once a plan exists, each replanning first runs one CEM iteration of ``light_candidates``
candidates around the shifted plan (which competes itself), and keeps its best where that pays
at least the score the last plan was predicted to pay minus ``light_margin``; only elsewhere
(the capture from chaos, a plan the sensed state no longer bears out) does the full search run.
On the model's own plant the shifted plan's prediction holds exactly, so most decisions of a
caught orbit are light: the benchmark's ``mpc`` simulates about 20 sequences per decision
instead of 384 (``python -m agents.planner_cost``). Without it the planner is the full search
at every decision, as it always was (tested against a frozen copy of the old code).

Random numbers come from the controller's own generator, seeded per episode in ``reset``:
the same seeds give the same episodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Sequence
from typing import Any

import numpy as np

from lce_jump_env.plant import HIST_LEN, BalloonBatch, plant_of

from .tasks import task_of, task_targets

__all__ = ["MPCConfig", "MPCController", "PhiObserver", "one_action_plant", "PERIODIC_TARGET",
           "expert_for"]

#: Apex height of the period-1 jumping orbit the MPC targets by default in ``LCEBalloonJump-v0``:
#: one jump per beat, h = 2.505 at I = 0.51 (2.49 at I = 0.46 to 2.52 at I = 0.56), Floquet
#: multiplier 2.3 (``python -m agents.orbit_search``). On 8 seeds of the cycle variant
#: (``python -m agents.evaluate mpc --env LCEBalloonJumpCycle-v0 --candidates 64 --episodes 8
#: --seed 20004 [--h-target 5.89]``): 8 of 8 stabilised, against 4 of 8 targeting the two-beat
#: orbit h = 5.89 (|multiplier| 2.1), where the others fell into a trap of small hops (h ~ 1.5).
PERIODIC_TARGET = 2.505



@dataclass(frozen=True)
class MPCConfig:
    """Settings of :class:`MPCController` (see the module docstring)."""

    n_candidates: int = 128
    horizon: int = 8
    hold: int = 7
    tail: int = 28
    iters: int = 3
    elite_frac: float = 0.1
    init_std: float = 0.5
    min_std: float = 0.05
    h_target: float | None = None
    sigma_target: float = 0.5
    w_target: float = 1.0
    w_pair: float = 1.0
    sigma_pair: float = 0.05
    lag: int = 1
    w_env: float = 1.0
    w_effort: float = 0.0
    n_score_apexes: int = 12
    warm_start: bool = True
    common_noise: bool = False
    w_prior: float = 0.0
    gate_pair: bool = False
    light_candidates: int = 0
    light_margin: float = 3.0

    def __post_init__(self) -> None:
        for name in ("n_candidates", "horizon", "hold", "iters", "lag", "n_score_apexes"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"MPCConfig.{name} must be a positive integer, got {v!r}")
        if not isinstance(self.tail, (int, np.integer)) or self.tail < 0:
            raise ValueError(f"MPCConfig.tail must be a non-negative integer, got {self.tail!r}")
        if not 0 < self.elite_frac <= 1:
            raise ValueError(f"MPCConfig.elite_frac must lie in (0, 1], got {self.elite_frac!r}")
        for name in ("init_std", "min_std", "sigma_target", "sigma_pair"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"MPCConfig.{name} must be a positive number, got {v!r}")
        if not isinstance(self.light_candidates, (int, np.integer)) or not (
                0 <= self.light_candidates <= self.n_candidates):
            raise ValueError(f"MPCConfig.light_candidates must be an integer in [0, "
                             f"n_candidates = {self.n_candidates}], got {self.light_candidates!r}")
        if not (np.isfinite(self.light_margin) and self.light_margin >= 0):
            raise ValueError(f"MPCConfig.light_margin must be a non-negative number, got "
                             f"{self.light_margin!r}")
        if self.n_score_apexes > HIST_LEN:
            raise ValueError(f"MPCConfig.n_score_apexes must be <= {HIST_LEN}, got {self.n_score_apexes}")

    @property
    def length(self) -> int:
        """Decisions simulated per candidate."""
        return self.horizon * self.hold + self.tail


def one_action_plant(venv: Any, who: str) -> BalloonBatch:
    """The plant of ``venv`` for a planner ``who`` that plans one action dimension (a
    ``ValueError`` naming the env's otherwise)."""
    core = plant_of(venv, who)
    if core.config.act_dim != 1:
        raise ValueError(f"{who} plans one action dimension; this env has {core.config.act_dim}")
    return core


class PhiObserver:
    """A planner's estimate of the cis fraction ``phi`` when the env does not observe it
    (``observe_phi=False``): the nominal model's prediction. After each decision the sensed
    state, with the current estimate of ``phi``, is stepped on a private batch under the
    action just taken, and the ``phi`` it ends with is the next estimate. ``phi`` relaxes
    (its equation is linear and contracting), and the rest of the state is re-read from the
    sensor every decision, so the estimate's error dies out within a few time units of a
    wrong start (:data:`PHI0`, the centre of the observation's scaling)."""

    PHI0 = 0.15

    def __init__(self, core: BalloonBatch):
        self.core = core
        self.sim = BalloonBatch(core.n, core.config, parallel=False)
        self.reset()

    def reset(self) -> None:
        self.phi = np.full(self.core.n, self.PHI0)

    def predict(self, actions: np.ndarray) -> None:
        """Advance the estimate over the decision that ``actions`` (n, d) start now."""
        sim = self.sim
        sim.restore(self.core.snapshot(sensed=True, phi=self.phi), slice(None))
        sim.step(np.asarray(actions, np.float32).reshape(sim.n, -1))
        phi = sim.phi
        ok = sim.ok & np.isfinite(phi)
        self.phi = np.where(ok, phi, self.PHI0)


class MPCController:
    """CEM model-predictive control on copies of a vector env's batch (batch controller).

    Use with :func:`lce_jump_env.control.controllers.rollout`, which calls :meth:`attach` with the vector
    env before the first decision. ``act_batch`` ignores the observations: the plan is made on
    the env's exact state.
    """

    def __init__(self, config: MPCConfig | None = None, **kw: Any):
        self.cfg = config if config is not None else MPCConfig(**kw)
        if config is not None and kw:
            raise TypeError("pass either config= or keyword settings, not both")
        self.core: BalloonBatch | None = None
        self.sim: BalloonBatch | None = None
        self.n_planned = 0
        #: plans kept after the light search alone (``light_candidates``), and candidate
        #: sequences simulated (the planner's cost in rollouts of ``length`` decisions)
        self.n_light = 0
        self.n_rollouts = 0

    # ----------------------------------------------------------------- batch protocol
    def attach(self, venv: Any) -> None:
        """Plan for the envs of ``venv`` (an ``LCEBalloonJumpVectorEnv``)."""
        self.core = core = one_action_plant(venv, "MPCController")
        n, c = core.n, self.cfg.n_candidates
        self.sim = BalloonBatch(n * c, core.config, parallel=True)
        self.phi_obs = None if core.config.sensor.observe_phi else PhiObserver(core)

    def reset(self, seeds: Sequence[int]) -> None:
        if self.phi_obs is not None:
            self.phi_obs.reset()
        self.rngs = [np.random.default_rng([int(s), 7]) for s in seeds]
        self.plan = np.zeros((len(seeds), self.cfg.horizon))
        self.k_in_block = np.zeros(len(seeds), dtype=np.int64)
        #: the score each env's plan was predicted to pay when it was made (-inf: none yet)
        self.last_score = np.full(len(seeds), -np.inf)

    def act_batch(self, obs: np.ndarray, infos: list[dict[str, Any]],
                  prior: np.ndarray | None = None) -> np.ndarray:
        """The actions of the current plans, replanning where a block ends. ``prior`` (one
        action per env, e.g. a learner's) starts the search of the first block there, and with
        ``w_prior > 0`` every candidate pays ``w_prior * (a_0 - prior)**2``: where the score is
        flat the plan keeps the prior (guided policy search; see :mod:`agents.imitate`)."""
        if self.core is None:
            raise RuntimeError("MPCController.attach(venv) must be called before act_batch")
        due = self.k_in_block % self.cfg.hold == 0
        if due.any():
            pr = None if prior is None else np.asarray(prior, float).reshape(-1)
            self._replan(np.flatnonzero(due), pr)
        a = self.plan[:, 0].copy()
        self.k_in_block += 1
        if self.phi_obs is not None:
            self.phi_obs.predict(a[:, None])
        return a[:, None]

    def _phi_estimate(self, rows: np.ndarray) -> np.ndarray | None:
        return None if self.phi_obs is None else self.phi_obs.phi[rows]

    # ----------------------------------------------------------------- planning
    def _replan(self, rows: np.ndarray, prior: np.ndarray | None = None) -> None:
        cfg = self.cfg
        if cfg.warm_start:  # the previous plan, shifted by one block
            mu = np.concatenate([self.plan[rows, 1:], self.plan[rows, -1:]], axis=1)
        else:  # every plan starts from the nominal control: a function of the state alone
            mu = np.zeros((rows.size, cfg.horizon))
        if prior is not None:
            mu[:, 0] = prior[rows]
        full = rows
        if cfg.light_candidates and prior is None:
            # the light search first where the last plan's score is known: one iteration of
            # light_candidates around the shifted plan, kept where it pays within light_margin
            # of what the last plan was predicted to pay; the full search elsewhere
            known = np.isfinite(self.last_score[rows])
            lr = rows[known]
            if lr.size:
                best, score = self._cem(lr, mu[known], cfg.light_candidates, 1, None)
                keep = score >= self.last_score[lr] - cfg.light_margin
                self.plan[lr[keep]] = best[keep].astype(np.float32)
                self.last_score[lr[keep]] = score[keep]
                self.n_light += int(keep.sum())
                full_mask = ~known
                full_mask[np.flatnonzero(known)[~keep]] = True
                full, mu = rows[full_mask], mu[full_mask]
        if full.size:
            best, score = self._cem(full, mu, cfg.n_candidates, cfg.iters, prior)
            self.plan[full] = best.astype(np.float32)
            self.last_score[full] = score
        self.k_in_block[rows] = 0
        self.n_planned += rows.size

    def _cem(self, rows: np.ndarray, mu: np.ndarray, c: int, iters: int,
             prior: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """``iters`` iterations of the cross-entropy method with ``c`` candidates per env from
        the means ``mu`` (rows.size, horizon): the last iteration's best candidate of each env
        and its score."""
        cfg = self.cfg
        B = cfg.horizon
        n_el = max(2, round(cfg.elite_frac * c))
        mu = mu.copy()
        sd = np.full_like(mu, cfg.init_std)
        best = mu.copy()
        best_score = np.full(rows.size, -np.inf)
        for it in range(iters):
            acts = np.empty((rows.size, c, B))
            for j, i in enumerate(rows):
                noise = (np.random.default_rng([it, 11]) if cfg.common_noise
                         else self.rngs[i]).standard_normal((c, B))
                acts[j] = np.clip(mu[j] + sd[j] * noise, -1.0, 1.0)
                acts[j, 0] = mu[j]  # the shifted previous plan always competes
            score = self._rollout(rows, acts.reshape(-1, B), c).reshape(rows.size, c)
            if prior is not None and cfg.w_prior:
                score -= cfg.w_prior * (acts[:, :, 0] - prior[rows, None]) ** 2
            order = np.argsort(-score, axis=1)
            el = np.take_along_axis(acts, order[:, :n_el, None], axis=1)
            mu, sd = el.mean(1), el.std(1) + cfg.min_std
            top = order[:, 0]
            best = acts[np.arange(rows.size), top]
            best_score = score[np.arange(rows.size), top]
        return best, best_score

    def _rollout(self, rows: np.ndarray, acts: np.ndarray, c: int | None = None) -> np.ndarray:
        """The score of every candidate of ``acts`` (``c`` per env of ``rows``, env-major)."""
        cfg, core, sim = self.cfg, self.core, self.sim
        c = cfg.n_candidates if c is None else c
        m = rows.size * c
        self.n_rollouts += m
        # the env receives float32 actions (the action space's dtype): plan with the same values
        acts = acts.astype(np.float32).astype(np.float64)
        snap = core.snapshot(rows, sensed=True, phi=self._phi_estimate(rows))
        sim.restore(snap, slice(0, m), np.repeat(np.arange(rows.size), c))
        n0 = sim.apex_count(slice(0, m))
        score = np.zeros(m)
        alive = np.ones(m, bool)
        for k in range(cfg.length):
            live = np.flatnonzero(alive)  # a failed candidate is not stepped again
            sim.step(acts[live, min(k // cfg.hold, cfg.horizon - 1)], live)
            ok = sim.ok[:m]
            score += np.where(alive & ok, sim.reward[:m], 0.0)
            alive &= ok
        score *= cfg.w_env
        score += self._apex_score(sim, m, n0)
        if cfg.w_effort:  # minimal intervention: the same score with less control wins
            score -= cfg.w_effort * np.mean(acts ** 2, axis=1)
        score[~alive] = -np.inf  # a numerical failure is never the plan
        return score

    def _apex_score(self, sim: BalloonBatch, m: int, n0: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        if cfg.h_target is None and cfg.w_pair == 0:
            return np.zeros(m)
        q = cfg.n_score_apexes
        nh = sim.apex_count(slice(0, m))
        h = sim.recent_apexes(q, slice(0, m))
        new = np.arange(q)[None, :] >= q - np.minimum(nh - n0, q)[:, None]
        have = nh[:, None] - q + np.arange(q)[None, :] >= 0
        out = np.zeros(m)
        if cfg.h_target is not None:
            out += cfg.w_target * (np.exp(-np.abs(h - cfg.h_target) / cfg.sigma_target) * new).sum(1)
        if cfg.w_pair:
            L = cfg.lag
            d = np.abs(h[:, L:] - h[:, :-L])
            pair = new[:, L:] & have[:, :-L]
            g = np.exp(-d / cfg.sigma_pair) * pair
            if cfg.gate_pair and cfg.h_target is not None:  # repeats count near the target only
                g *= np.exp(-np.abs(h[:, L:] - cfg.h_target) / cfg.sigma_target)
            out += cfg.w_pair * g.sum(1)
        return out


def expert_for(env_id: str, env_kwargs: dict[str, Any], h_target: float | None, candidates: int,
               horizon: int = 8, w_pair: float = 1.0, **extra: Any) -> MPCController:
    """The MPC expert of ``env_id``: one plan per beating cycle (7 decisions of 0.5, or one
    decision of the cycle or apex variants, which decide once per beat or per jump),
    ``horizon`` cycles ahead."""
    import gymnasium as gym

    kw = {**(gym.spec(env_id).kwargs or {}), **env_kwargs}
    task = task_of(env_id, env_kwargs)
    period, _, _ = task_targets(task)
    common = dict(n_candidates=candidates, horizon=horizon, h_target=h_target, lag=period,
                  w_pair=w_pair, **extra)
    if kw.get("decision", "fixed") in ("cycle", "apex"):
        return MPCController(hold=1, tail=4, **common)
    return MPCController(**common)
