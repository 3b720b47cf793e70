"""An exhaustive tree search over a few action levels, on copies of the env's batch (a planner).

At every decision :class:`TreeSearchController` simulates *every* sequence of ``levels`` over
the next ``depth`` decisions (``len(levels) ** depth`` sequences; 64 for the default bang-bang
``(-1, +1)`` over 6 beats) from the sensed state, scores each by what its apexes pay
(``h - offset`` per apex: the mean-apex objective of ``configs/ppo_height_offset.yaml``) and
takes the first action of the best sequence, then searches again at the next decision
(receding horizon). There is nothing random in it: a planner of the height task that is a
function of the state alone, so its episodes are the same batched or one env per seed.

It is an upper bound for the height policies, not a policy (it simulates the simulator): on
``height_cycle`` (one decision per beat) 6 beats of bang-bang search jump 17 % higher than
the best constant, 8 beats (the benchmark's ``tree`` row, ``docs/benchmark.md``, ``height_cycle``)
57 % (mean apex 7.03 against 4.49). The gain is not monotone in the depth (1-4 beats do no
better than the constant): high jumps are prepared over several beats.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lce_jump_env.params import check_levels, check_number
from lce_jump_env.plant import HIST_LEN, BalloonBatch

from .mpc import PhiObserver, one_action_plant

__all__ = ["TreeConfig", "TreeSearchController"]


@dataclass(frozen=True)
class TreeConfig:
    """``depth`` decisions ahead over the candidate ``levels`` (normalised actions in
    [-1, 1]); each apex of a sequence pays ``h - offset``."""

    depth: int = 6
    levels: tuple[float, ...] = (-1.0, 1.0)
    offset: float = 5.0

    def __post_init__(self) -> None:
        check_number("TreeConfig.depth", self.depth, integer=True, low=1, high=12)
        check_levels("TreeConfig.levels", self.levels)
        check_number("TreeConfig.offset", self.offset)
        if len(self.levels) ** self.depth > 4096:
            raise ValueError(f"TreeConfig: {len(self.levels)} levels ** depth {self.depth} = "
                             f"{len(self.levels) ** self.depth} sequences per env; at most 4096")

    @property
    def sequences(self) -> np.ndarray:
        """Every sequence, ``(len(levels) ** depth, depth)``, as the float32 actions the env
        receives."""
        return np.array(list(itertools.product(self.levels, repeat=self.depth)), np.float32)


class TreeSearchController:
    """Exhaustive receding-horizon search on copies of a vector env's batch (batch controller:
    :meth:`attach`, :meth:`reset`, :meth:`act_batch`). Plans one action dimension, from the
    sensed state (and the model's ``phi`` where the env does not observe it).

    The tree is simulated level by level (each node stepped once, its children copies of it:
    ``L + L**2 + ... + L**depth`` simulated decisions instead of ``depth * L**depth``) and kept
    between decisions: where the sensed state is bit for bit the node the planner predicted
    for the action it took (an exact model: no sensor noise, no plant mismatch), the subtree
    of that node is the new tree and only its new last level is simulated (``L**depth``
    decisions, one kernel call). Elsewhere the tree is grown again from the sensed state. The
    scores are those of simulating every sequence from the sensed state, bit for bit (the
    kernel's step is a function of the copied state alone; ``tests/test_planners_speed.py``).
    """

    needs_info = False

    def __init__(self, config: TreeConfig | None = None, *, reference: bool = False, **kw: Any):
        if config is not None and kw:
            raise TypeError("pass either config= or keyword settings, not both")
        self.cfg = config if config is not None else TreeConfig(**kw)
        #: simulate every sequence from the sensed state at every decision (the same scores,
        #: ``depth * L**depth`` simulated decisions: the yardstick of ``bench_env --planners``)
        self.reference = bool(reference)
        self.seqs = self.cfg.sequences
        self.core: BalloonBatch | None = None
        self.sim: BalloonBatch | None = None
        self._tree: list[tuple[dict[str, np.ndarray], np.ndarray]] | None = None
        #: decisions whose tree was grown from the root, and those that reused the last one
        self.n_grown = 0
        self.n_reused = 0
        #: decisions taken (one per env and call of act_batch) and decisions simulated on the
        #: private batch for them (the planner's cost)
        self.n_decided = 0
        self.n_simulated = 0

    def attach(self, venv: Any) -> None:
        self.core = core = one_action_plant(venv, "TreeSearchController")
        self.sim = BalloonBatch(core.n * len(self.seqs), core.config, parallel=True)
        self.phi_obs = None if core.config.sensor.observe_phi else PhiObserver(core)
        self._tree = None

    def reset(self, seeds: Sequence[int]) -> None:
        if self.phi_obs is not None:
            self.phi_obs.reset()
        self._tree = None

    # ------------------------------------------------------------------ the tree
    def _rows(self, d: int, envs: np.ndarray) -> np.ndarray:
        """The rows of level ``d`` (``L**d`` nodes per env, env-major) of ``envs``."""
        w = len(self.cfg.levels) ** d
        return (envs[:, None] * w + np.arange(w)[None, :]).reshape(-1)

    def _children(self, snap: dict[str, np.ndarray], alive: np.ndarray) -> np.ndarray:
        """Step every live node of ``snap`` under each level, on rows ``0 ..`` of the private
        batch (node ``j``'s children are rows ``j * L .. j * L + L - 1``, in the order of
        :attr:`TreeConfig.levels`), where they stay; returns which children live (a failed
        node has no live children: it is not stepped again)."""
        sim, lv = self.sim, np.asarray(self.cfg.levels, np.float32).astype(np.float64)
        L, m = len(lv), alive.size
        sim.restore(snap, slice(0, m * L), np.repeat(np.arange(m), L))
        child_alive = np.repeat(alive, L)
        live = np.flatnonzero(child_alive)
        sim.step(np.tile(lv, m)[live], live)
        self.n_simulated += live.size
        child_alive &= sim.ok[:m * L]
        return child_alive

    def _grow(self, root: dict[str, np.ndarray], envs: np.ndarray,
              tree: list[tuple[dict[str, np.ndarray], np.ndarray]]) -> None:
        """Levels ``0 .. depth - 1`` of ``envs`` from their roots, written into ``tree``."""
        snap = {k: v[envs] for k, v in root.items()}
        alive = np.ones(envs.size, bool)
        self._put(tree, 0, envs, snap, alive)
        for d in range(1, self.cfg.depth):
            alive = self._children(snap, alive)
            snap = self.sim.snapshot(np.arange(alive.size))
            self._put(tree, d, envs, snap, alive)

    def _put(self, tree: list, d: int, envs: np.ndarray, snap: dict[str, np.ndarray],
             alive: np.ndarray) -> None:
        rows = self._rows(d, envs)
        lvl, al = tree[d]
        for k, v in snap.items():
            lvl[k][rows] = v
        al[rows] = alive

    def scores(self) -> np.ndarray:
        """What every sequence pays from the current state, ``(n, len(sequences))``
        (``-inf`` where the simulation of a sequence failed)."""
        core, sim, seqs = self.core, self.sim, self.seqs
        if core is None:
            raise RuntimeError("TreeSearchController.attach(venv) must be called first")
        K, n, D = len(seqs), core.n, self.cfg.depth
        phi = None if self.phi_obs is None else self.phi_obs.phi
        root = core.snapshot(sensed=True, phi=phi)
        if self.reference:
            return self._reference_scores(root)
        tree = self._tree
        if tree is None:
            L = len(self.cfg.levels)
            tree = [({k: np.empty((n * L ** d,) + v.shape[1:], v.dtype) for k, v in root.items()},
                     np.zeros(n * L ** d, bool)) for d in range(D)]
            fresh = np.arange(n)
        else:  # reuse where the root is the predicted node, bit for bit
            same = np.ones(n, bool)
            for k, v in root.items():
                a, b = v.reshape(n, -1), tree[0][0][k].reshape(n, -1)
                same &= (a.view(np.uint8).reshape(n, -1) == b.view(np.uint8).reshape(n, -1)).all(1)
            fresh = np.flatnonzero(~same)
        if fresh.size:
            self._grow(root, fresh, tree)
        self.n_grown += fresh.size
        self.n_reused += n - fresh.size
        self._tree = tree
        # the last level of every env, one kernel call: the leaves, row j = sequence j % K of env j // K
        alive = self._children(*tree[D - 1])
        n0 = np.repeat(core.apex_count(), K)
        q = HIST_LEN
        new_n = np.minimum(sim.apex_count(slice(0, n * K)) - n0, q)
        h = sim.recent_apexes(q, slice(0, n * K))
        new = np.arange(q)[None, :] >= q - new_n[:, None]
        score = ((h - self.cfg.offset) * new).sum(1)
        score[~alive] = -math.inf
        self._alive = alive
        return score.reshape(n, K)

    def _reference_scores(self, root: dict[str, np.ndarray]) -> np.ndarray:
        """:meth:`scores` by simulating every sequence from the root, depth by depth."""
        sim, seqs, n = self.sim, self.seqs, self.core.n
        K = len(seqs)
        sim.restore(root, slice(None), np.repeat(np.arange(n), K))
        acts = np.tile(seqs, (n, 1)).astype(np.float64)
        n0 = sim.apex_count()
        alive = np.ones(n * K, bool)
        for d in range(self.cfg.depth):
            live = np.flatnonzero(alive)
            sim.step(acts[live, d], live)
            self.n_simulated += live.size
            alive &= sim.ok
        q = HIST_LEN
        new_n = np.minimum(sim.apex_count() - n0, q)
        h = sim.recent_apexes(q)
        new = np.arange(q)[None, :] >= q - new_n[:, None]
        score = ((h - self.cfg.offset) * new).sum(1)
        score[~alive] = -math.inf
        return score.reshape(n, K)

    def _advance(self, best: np.ndarray) -> None:
        """Keep the subtree under each env's chosen first action (level ``d + 1`` becomes
        level ``d``; the leaves, still in the private batch, become level ``depth - 1``)."""
        tree, L, D = self._tree, len(self.cfg.levels), self.cfg.depth
        n = best.size
        first = best // L ** (D - 1)  # the index of the first action in the levels
        out = []
        for d in range(D):  # new level d: old level d + 1, the subtree of `first`
            w = L ** d
            rows = ((np.arange(n) * L + first)[:, None] * w + np.arange(w)[None, :]).reshape(-1)
            if d + 1 < D:
                lvl, al = tree[d + 1]
                out.append(({k: v[rows] for k, v in lvl.items()}, al[rows]))
            else:
                out.append((self.sim.snapshot(rows), self._alive[rows]))
        self._tree = out

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        """The first action of every env's best sequence (the first best one on ties)."""
        best = np.argmax(self.scores(), axis=1)
        self.n_decided += best.size
        if not self.reference:
            self._advance(best)
        a = self.seqs[best, 0].astype(np.float64)[:, None]
        if self.phi_obs is not None:
            self.phi_obs.predict(a)
        return a
