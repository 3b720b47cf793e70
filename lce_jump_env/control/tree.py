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
the best constant, 8 beats (the benchmark's ``tree`` row, ``docs/benchmark_additions/height``)
57 % (mean apex 7.03 against 4.49). The gain is not monotone in the depth (1-4 beats do no
better than the constant): high jumps are prepared over several beats.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any, Sequence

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
    sensed state (and the model's ``phi`` where the env does not observe it)."""

    needs_info = False

    def __init__(self, config: TreeConfig | None = None, **kw: Any):
        if config is not None and kw:
            raise TypeError("pass either config= or keyword settings, not both")
        self.cfg = config if config is not None else TreeConfig(**kw)
        self.seqs = self.cfg.sequences
        self.core: BalloonBatch | None = None
        self.sim: BalloonBatch | None = None

    def attach(self, venv: Any) -> None:
        self.core = core = one_action_plant(venv, "TreeSearchController")
        self.sim = BalloonBatch(core.n * len(self.seqs), core.config, parallel=True)
        self.phi_obs = None if core.config.sensor.observe_phi else PhiObserver(core)

    def reset(self, seeds: Sequence[int]) -> None:
        if self.phi_obs is not None:
            self.phi_obs.reset()

    def scores(self) -> np.ndarray:
        """What every sequence pays from the current state, ``(n, len(sequences))``
        (``-inf`` where the simulation of a sequence failed)."""
        core, sim, seqs = self.core, self.sim, self.seqs
        if core is None:
            raise RuntimeError("TreeSearchController.attach(venv) must be called first")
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
        """The first action of every env's best sequence (the first best one on ties)."""
        best = np.argmax(self.scores(), axis=1)
        a = self.seqs[best, 0].astype(np.float64)[:, None]
        if self.phi_obs is not None:
            self.phi_obs.predict(a)
        return a
