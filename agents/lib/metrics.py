"""Chaos-control metrics of one episode, and confidence intervals over seeds.

An episode is summarised by its apex heights ``h_n`` (the Poincare section of the jumping: the
top of every jump) and its actions. The return error is ``e_n = |h_n - h_(n-k)|`` for the target
period ``k``; the orbit counts as stabilised from the first return after which every ``e_n``
stays below ``tol`` to the end of the episode, with at least ``window`` such returns (the
env's ``is_success`` asks the same of the last ``window`` returns).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from lce_jump_env import analysis

__all__ = ["episode_metrics", "return_errors", "returns_to_stabilise", "mean_ci", "wilson_ci",
           "METRIC_KEYS", "json_safe", "strict_json"]

#: the keys of :func:`episode_metrics`, in table order
METRIC_KEYS = ("success", "returns_to_stabilise", "return_error", "apex_mean", "apex_std",
               "apex_max", "period", "zero_one_K", "control_effort", "n_returns", "episode_return")


def json_safe(obj: Any) -> Any:
    """``obj`` with every non-finite float (NaN, inf) replaced by ``None`` and NumPy scalars and
    arrays turned into Python ones, recursively: what strict JSON can hold."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def strict_json(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`json_safe` ``(obj)``: ``null`` where a value is NaN or infinite
    (bare ``NaN`` is not JSON and strict readers refuse it)."""
    import json

    return json.dumps(json_safe(obj), allow_nan=False, **kwargs)


def return_errors(apex: Sequence[float], period: int = 1) -> np.ndarray:
    """``|h_n - h_(n-period)|`` for ``n >= period``."""
    h = np.asarray(apex, dtype=float)
    if h.size <= period:
        return np.zeros(0)
    return np.abs(h[period:] - h[:-period])


def returns_to_stabilise(errors: np.ndarray, tol: float, window: int) -> float:
    """Index (in returns) of the first error after which all stay ``< tol``; NaN if the last
    ``window`` errors do not all meet ``tol``."""
    e = np.asarray(errors)
    if e.size < window or not np.all(e[-window:] < tol):
        return math.nan
    bad = np.flatnonzero(e >= tol)
    return float(bad[-1] + 1) if bad.size else 0.0


def episode_metrics(apex: Sequence[float], actions: Sequence[Any] | np.ndarray, *,
                    period: int = 1, tol: float = 0.05, window: int = 10,
                    episode_return: float = math.nan,
                    success: bool | None = None) -> dict[str, float]:
    """The metrics of one episode (keys :data:`METRIC_KEYS`).

    ``return_error`` is the mean of ``e_n`` over the second half of the returns (after the
    transient); ``period`` the smallest period (<= 16) of the last 32 apex heights within
    ``tol``, 0 if none; ``zero_one_K`` the 0-1 test of the apex heights (NaN under 50 returns);
    ``control_effort`` the mean of ``a**2`` over the steps (actions clipped to [-1, 1]).
    ``success`` defaults to the last ``window`` errors all below ``tol``.
    """
    h = np.asarray(apex, dtype=float)
    a = np.clip(np.asarray(actions, dtype=float), -1.0, 1.0)
    e = return_errors(h, period)
    stab = returns_to_stabilise(e, tol, window)
    if success is None:
        success = not math.isnan(stab)
    p = analysis.detect_period(h[-32:], max_period=16, rtol=0.0, atol=tol) if h.size >= 8 else None
    K = math.nan
    if h.size >= 50:
        try:
            K = float(analysis.zero_one_test(h))
        except Exception:  # noqa: BLE001 - a failed test is reported as NaN, not a crash
            K = math.nan
    half = e[e.size // 2:]
    return {
        "success": float(bool(success)),
        "returns_to_stabilise": stab,
        "return_error": float(half.mean()) if half.size else math.nan,
        "apex_mean": float(h.mean()) if h.size else math.nan,
        "apex_std": float(h.std()) if h.size else math.nan,
        "apex_max": float(h.max()) if h.size else math.nan,
        "period": float(p or 0),
        "zero_one_K": K,
        "control_effort": float(np.mean(a ** 2)) if a.size else 0.0,
        "n_returns": float(h.size),
        "episode_return": float(episode_return),
    }


def mean_ci(x: Sequence[float], level: float = 0.95, n_boot: int = 2000, seed: int = 0
            ) -> tuple[float, float, float, int]:
    """Mean of the finite values of ``x`` and its percentile-bootstrap interval:
    ``(mean, low, high, n)``; NaNs when no value is finite."""
    v = np.asarray(x, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan, math.nan, 0
    if v.size == 1:
        return float(v[0]), float(v[0]), float(v[0]), 1
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, (n_boot, v.size))].mean(axis=1)
    q = (1 - level) / 2
    return float(v.mean()), float(np.quantile(means, q)), float(np.quantile(means, 1 - q)), int(v.size)


def wilson_ci(k: int, n: int, z: float = 1.959964) -> tuple[float, float, float]:
    """Proportion ``k / n`` and its Wilson score interval (95 % by default)."""
    if n == 0:
        return math.nan, math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return p, max(0.0, c - h), min(1.0, c + h)
