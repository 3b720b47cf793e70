"""The faster planners against their reference implementations, on fixed seeds.

``tree`` keeps its arithmetic (the tree is simulated level by level and reused where the model
predicted the sensed state bit for bit): its actions equal the reference's bit for bit, under
the exact model and under a disturbed sensor (where the tree is grown again every decision).
The reference implementations are the code the planners had before (issue 28), kept here.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env  # noqa: F401  (registers the envs)
from agents.lib.episodes import run_episodes
from lce_jump_env.control.mpc import MPCConfig, MPCController, PhiObserver, one_action_plant
from lce_jump_env.control.policies import PlannerPolicy
from lce_jump_env.control.tree import TreeConfig, TreeSearchController
from lce_jump_env.plant import HIST_LEN, BalloonBatch

HEIGHT = "LCEBalloonJumpHeightCycle-v0"
CYCLE = "LCEBalloonJumpCycle-v0"


class ReferenceTree:
    """The tree search as it was: every sequence simulated from the sensed state, depth by
    depth, at every decision."""

    needs_info = False

    def __init__(self, config: TreeConfig):
        self.cfg = config
        self.seqs = config.sequences

    def attach(self, venv: Any) -> None:
        self.core = core = one_action_plant(venv, "ReferenceTree")
        self.sim = BalloonBatch(core.n * len(self.seqs), core.config, parallel=True)
        self.phi_obs = None if core.config.sensor.observe_phi else PhiObserver(core)

    def reset(self, seeds: Sequence[int]) -> None:
        if self.phi_obs is not None:
            self.phi_obs.reset()

    def scores(self) -> np.ndarray:
        core, sim, seqs = self.core, self.sim, self.seqs
        K, n = len(seqs), core.n
        phi = None if self.phi_obs is None else self.phi_obs.phi
        sim.restore(core.snapshot(sensed=True, phi=phi), slice(None), np.repeat(np.arange(n), K))
        acts = np.tile(seqs, (n, 1)).astype(np.float64)
        n0 = sim.apex_count()
        alive = np.ones(n * K, bool)
        for d in range(self.cfg.depth):
            live = np.flatnonzero(alive)
            sim.step(acts[live, d], live)
            alive &= sim.ok
        q = HIST_LEN
        new_n = np.minimum(sim.apex_count() - n0, q)
        h = sim.recent_apexes(q)
        new = np.arange(q)[None, :] >= q - new_n[:, None]
        score = ((h - self.cfg.offset) * new).sum(1)
        score[~alive] = -math.inf
        return score.reshape(n, K)

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        best = np.argmax(self.scores(), axis=1)
        a = self.seqs[best, 0].astype(np.float64)[:, None]
        if self.phi_obs is not None:
            self.phi_obs.predict(a)
        return a


class ReferenceMPC:
    """The sampling planner as it was (lce_jump_env.control.mpc.MPCController before the light
    search), kept verbatim as the yardstick."""

    def __init__(self, config: MPCConfig | None = None, **kw: Any):
        self.cfg = config if config is not None else MPCConfig(**kw)
        if config is not None and kw:
            raise TypeError("pass either config= or keyword settings, not both")
        self.core: BalloonBatch | None = None
        self.sim: BalloonBatch | None = None
        self.n_planned = 0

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
        c, B = cfg.n_candidates, cfg.horizon
        n_el = max(2, int(round(cfg.elite_frac * c)))
        if cfg.warm_start:  # the previous plan, shifted by one block
            mu = np.concatenate([self.plan[rows, 1:], self.plan[rows, -1:]], axis=1)
        else:  # every plan starts from the nominal control: a function of the state alone
            mu = np.zeros((rows.size, B))
        if prior is not None:
            mu[:, 0] = prior[rows]
        sd = np.full_like(mu, cfg.init_std)
        best = mu.copy()
        for it in range(cfg.iters):
            acts = np.empty((rows.size, c, B))
            for j, i in enumerate(rows):
                noise = (np.random.default_rng([it, 11]) if cfg.common_noise
                         else self.rngs[i]).standard_normal((c, B))
                acts[j] = np.clip(mu[j] + sd[j] * noise, -1.0, 1.0)
                acts[j, 0] = mu[j]  # the shifted previous plan always competes
            score = self._rollout(rows, acts.reshape(-1, B)).reshape(rows.size, c)
            if prior is not None and cfg.w_prior:
                score -= cfg.w_prior * (acts[:, :, 0] - prior[rows, None]) ** 2
            order = np.argsort(-score, axis=1)
            for j in range(rows.size):
                el = acts[j, order[j, :n_el]]
                mu[j], sd[j] = el.mean(0), el.std(0) + cfg.min_std
                best[j] = acts[j, order[j, 0]]
        self.plan[rows] = best.astype(np.float32)
        self.k_in_block[rows] = 0
        self.n_planned += rows.size

    def _rollout(self, rows: np.ndarray, acts: np.ndarray) -> np.ndarray:
        cfg, core, sim = self.cfg, self.core, self.sim
        c = cfg.n_candidates
        m = rows.size * c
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


def _hashes(factory, seeds, steps, env_id=HEIGHT, **kw):
    pol = PlannerPolicy("p", env_id, {}, factory)
    return [o.actions_hash for o in run_episodes(pol, seeds, base_kwargs=kw, steps=steps)]


#: a small sampling planner of the cycle variant (the benchmark's shape: one decision per block)
SMALL = dict(n_candidates=8, horizon=3, hold=1, tail=2, iters=2, h_target=2.505, w_pair=1.0)


@pytest.mark.parametrize("cond", [{}, {"obs_noise": 1e-3}, {"observe_phi": False}])
def test_mpc_without_the_light_search_acts_as_the_reference_bit_for_bit(cond):
    seeds = [20000, 20001, 20002]
    new = _hashes(lambda n: MPCController(**SMALL), seeds, 12, env_id=CYCLE, **cond)
    assert new == _hashes(lambda n: ReferenceMPC(**SMALL), seeds, 12, env_id=CYCLE, **cond)


def test_mpc_with_a_prior_acts_as_the_reference_bit_for_bit():
    venv = gym.make_vec(CYCLE, num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=[7, 8])
    cfg = MPCConfig(**SMALL, w_prior=0.5)
    new, ref = MPCController(cfg), ReferenceMPC(cfg)
    for c in (new, ref):
        c.attach(venv)
        c.reset([7, 8])
    prior = np.array([0.3, -0.6])
    for _ in range(4):
        a = new.act_batch(None, [], prior)
        np.testing.assert_array_equal(a, ref.act_batch(None, [], prior))
        venv.step(a.astype(np.float32))
    venv.close()


def test_the_light_search_is_batch_invariant_and_mostly_light():
    """The light search changes the algorithm (its outcomes are compared with the reference's
    on the benchmark seeds in docs/benchmark.md): here, one env at a time gives the same
    episodes, and once the jumping is caught most plans are the light search's."""
    made = []

    def fast(n):
        made.append(MPCController(**SMALL, light_candidates=4, light_margin=3.0))
        return made[-1]

    seeds = [20000, 20001, 20002]
    together = _hashes(fast, seeds, 30, env_id=CYCLE)
    c = made[0]
    assert 0 < c.n_light < c.n_planned and c.n_planned == 3 * 30
    assert c.n_rollouts < 0.7 * c.n_planned * SMALL["n_candidates"] * SMALL["iters"]
    assert [_hashes(fast, [s], 30, env_id=CYCLE)[0] for s in seeds] == together


def test_light_search_settings_are_checked_by_name():
    with pytest.raises(ValueError, match="light_candidates"):
        MPCConfig(n_candidates=8, light_candidates=9)
    with pytest.raises(ValueError, match="light_margin"):
        MPCConfig(light_margin=-1.0)


@pytest.mark.parametrize("cond", [{}, {"obs_noise": 1e-3}, {"observe_phi": False}])
def test_tree_acts_as_the_reference_bit_for_bit(cond):
    cfg = TreeConfig(depth=3, levels=(-1.0, 1.0))
    seeds = [20000, 20001, 20002]
    made = []

    def fast(n):
        made.append(TreeSearchController(cfg))
        return made[-1]

    new = _hashes(fast, seeds, 25, **cond)
    assert new == _hashes(lambda n: ReferenceTree(cfg), seeds, 25, **cond)
    assert new == _hashes(lambda n: TreeSearchController(cfg, reference=True), seeds, 25, **cond)
    if not cond:  # the exact model: every decision after the first reuses the last tree
        assert made[0].n_grown == 3 and made[0].n_reused == 3 * 24
    # one env at a time gives the same episodes
    assert [_hashes(fast, [s], 25, **cond)[0] for s in seeds] == new


def test_tree_with_three_levels_matches_the_reference():
    """Three levels (the sequence order of itertools.product) and scores() called twice (the
    kept tree is not advanced by scoring)."""
    cfg = TreeConfig(depth=2, levels=(-1.0, 0.0, 1.0), offset=4.0)
    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        task="height")
    venv.reset(seed=[3, 4])
    fast, ref = TreeSearchController(cfg), ReferenceTree(cfg)
    for c in (fast, ref):
        c.attach(venv)
        c.reset([3, 4])
    assert np.array_equal(cfg.sequences, np.array(list(itertools.product(cfg.levels, repeat=2)),
                                                   np.float32))
    for _ in range(6):
        s = ref.scores()
        np.testing.assert_array_equal(fast.scores(), s)
        np.testing.assert_array_equal(fast.scores(), s)
        a = fast.act_batch(None)
        np.testing.assert_array_equal(a, ref.act_batch(None))
        venv.step(a.astype(np.float32))
    assert fast.n_reused > 0
    venv.close()


def test_planner_cost_refuses_bad_numbers_and_prints_its_table(capsys):
    from agents import planner_cost

    with pytest.raises(SystemExit):
        planner_cost.main(["--envs", "0"])
    assert "--envs must be at least 1" in capsys.readouterr().err
    row = {"planner": "tree", "case": "height_cycle", "ref": 10.0, "new": 2.0, "ratio": 5.0,
           "ref_cpu": 12.0, "new_cpu": 3.0, "cpu_ratio": 4.0, "kernel": 0.95, "sim_ref": 2048,
           "sim_new": 258}
    lines = planner_cost.table([row])
    assert lines[2] == ("| tree | height_cycle | 10.00 | 2.00 | 5.0x | 12.00 | 3.00 | 4.0x | 95 % "
                        "| 2048 / 258 |")
