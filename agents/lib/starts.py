"""Start states of a reverse curriculum (Florensa et al., CoRL 2017): sampling a start-state
pool by how many beats before capture each state lies (:mod:`agents.curriculum` collects the
pool; :mod:`agents.train` and :mod:`agents.imitate` start episodes from it)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["StartSampler", "make_callback"]


@dataclass
class StartSampler:
    """Reset options for the SB3 adapter's ``reset_options_fn``: a pool state at most
    ``depth`` beats before capture, or (probability ``p_default``) the task's own start."""

    states: np.ndarray
    beats: np.ndarray
    max_depth: int = 60
    ramp: float = 0.6
    p_default: float = 0.2
    seed: int = 0
    progress: float = 0.0

    def __post_init__(self) -> None:
        ok = self.beats >= 0
        if not ok.any():
            raise ValueError("the start-state pool has no captured episode: collect more")
        self.states, self.beats = self.states[ok], self.beats[ok]
        order = np.argsort(self.beats, kind="stable")
        self.states, self.beats = self.states[order], self.beats[order]
        self.levels = np.unique(self.beats)
        self.rng = np.random.default_rng(self.seed)

    @classmethod
    def load(cls, path: str | Path, **kw: Any) -> "StartSampler":
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"no start-state pool {str(p)!r}; make one with "
                                    f"python -m agents.curriculum --out {p}")
        d = np.load(p)
        return cls(d["states"], d["beats_to_capture"], **kw)

    @property
    def depth(self) -> int:
        return int(round(self.max_depth * min(1.0, self.progress / self.ramp)))

    def __call__(self, i: int) -> dict[str, Any] | None:
        """Options of the next start of env ``i``: first a number of beats before capture,
        uniform over the levels present up to ``depth`` (most pool states lie on the orbit
        after capture: drawing states uniformly would rarely start before it), then a state
        of that level."""
        if self.rng.random() < self.p_default:
            return None
        levels = self.levels[self.levels <= self.depth]
        b = levels[int(self.rng.integers(levels.size))]
        lo, hi = np.searchsorted(self.beats, [b, b + 1])
        k = int(self.rng.integers(lo, hi))
        return {"state": self.states[k].tolist(), "warmup": 0.0}


def make_callback(sampler: StartSampler, total: int):
    """An SB3 callback that advances ``sampler.progress`` and logs ``curriculum/depth``."""
    from stable_baselines3.common.callbacks import BaseCallback

    class CurriculumCallback(BaseCallback):
        def _on_rollout_start(self) -> None:
            sampler.progress = self.model.num_timesteps / max(total, 1)
            self.logger.record("curriculum/depth", sampler.depth)

        def _on_step(self) -> bool:
            return True

    return CurriculumCallback()
