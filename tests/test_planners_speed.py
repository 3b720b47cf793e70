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
from lce_jump_env.control.mpc import PhiObserver, one_action_plant
from lce_jump_env.control.policies import PlannerPolicy
from lce_jump_env.control.tree import TreeConfig, TreeSearchController
from lce_jump_env.plant import HIST_LEN, BalloonBatch

HEIGHT = "LCEBalloonJumpHeightCycle-v0"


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


def _hashes(factory, seeds, steps, env_id=HEIGHT, **kw):
    pol = PlannerPolicy("p", env_id, {}, factory)
    return [o.actions_hash for o in run_episodes(pol, seeds, base_kwargs=kw, steps=steps)]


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
