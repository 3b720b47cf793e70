"""Paired statistics for comparing controllers on the same seeds.

In a chaotic system one run is one sample, and two controllers run on the same seeds give
paired samples: the start, the noise and the plant of episode ``i`` are the same for both.
:func:`mcnemar` compares success rates (the exact binomial test on the discordant pairs),
:func:`paired_bootstrap` the mean of a continuous metric (a percentile interval of the mean
paired difference, and a two-sided bootstrap p-value). A claim "A beats B" is made only when the
test says so at 95 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .metrics import wilson_ci

__all__ = ["McNemar", "PairedDiff", "mcnemar", "paired_bootstrap", "wilson_ci"]


@dataclass(frozen=True)
class McNemar:
    """``a_only``: pairs where only A succeeded, ``b_only``: only B; ``p``: two-sided exact."""

    a_only: int
    b_only: int
    p: float

    @property
    def a_better(self) -> bool:
        return self.a_only > self.b_only and self.p < 0.05

    @property
    def b_better(self) -> bool:
        return self.b_only > self.a_only and self.p < 0.05


def _binom_two_sided(k: int, n: int) -> float:
    """Two-sided exact p of ``k`` of ``n`` under Binomial(n, 1/2) (doubling the smaller tail)."""
    if n == 0:
        return 1.0
    k = min(k, n - k)
    tail = sum(math.comb(n, j) for j in range(k + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)


def mcnemar(a: Sequence[bool], b: Sequence[bool]) -> McNemar:
    """Exact McNemar test of paired successes ``a`` and ``b`` (same seeds, same order)."""
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    if a.shape != b.shape:
        raise ValueError(f"mcnemar: paired samples need equal lengths, got {a.shape} and {b.shape}")
    n10, n01 = int(np.sum(a & ~b)), int(np.sum(~a & b))
    return McNemar(n10, n01, _binom_two_sided(n10, n10 + n01))


@dataclass(frozen=True)
class PairedDiff:
    """Mean of ``a - b`` over the pairs, its percentile interval, and the bootstrap p."""

    mean: float
    low: float
    high: float
    p: float
    n: int

    @property
    def a_better(self) -> bool:
        return self.low > 0

    @property
    def b_better(self) -> bool:
        return self.high < 0


def paired_bootstrap(a: Sequence[float], b: Sequence[float], *, level: float = 0.95,
                     n_boot: int = 10_000, seed: int = 0) -> PairedDiff:
    """Paired bootstrap of the mean difference ``a - b`` (pairs with a NaN are dropped)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        raise ValueError(f"paired_bootstrap: paired samples need equal lengths, got {a.shape} "
                         f"and {b.shape}")
    d = (a - b)[np.isfinite(a) & np.isfinite(b)]
    if d.size == 0:
        return PairedDiff(math.nan, math.nan, math.nan, math.nan, 0)
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, d.size, (n_boot, d.size))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    # two-sided p: how often the resampled mean lies on the other side of 0 (doubled)
    p = 2.0 * min(np.mean(means <= 0), np.mean(means >= 0)) if d.std() > 0 else \
        (1.0 if d.mean() == 0 else 0.0)
    return PairedDiff(float(d.mean()), float(lo), float(hi), float(min(1.0, p)), int(d.size))
