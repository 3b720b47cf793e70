"""One controller per env of a batch (the batch protocol the vector-env rollouts use)."""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

__all__ = ["Batch"]


class Batch:
    """One controller per env of a batch, built by ``factory()``."""

    def __init__(self, factory: Callable[[], Any], n: int):
        self.ctrls = [factory() for _ in range(n)]

    def reset(self, seeds: Sequence[int]) -> None:
        for c, s in zip(self.ctrls, seeds):
            c.reset(s)

    def act_batch(self, obs: np.ndarray, infos: list[dict[str, Any]]) -> np.ndarray:
        return np.stack([np.asarray(c.act(o, i), float).reshape(-1)
                         for c, o, i in zip(self.ctrls, obs, infos)])
