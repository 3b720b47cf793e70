"""A policy that acts from the observation with a learned action value (what :mod:`agents.fqi`
trains), its features, and the exact one-beat transitions it is trained on.

On a one-decision-per-cycle env (``decision='cycle'``) the observation at a decision holds the
section state ``x = (y, ydot, r, phi)`` at a maximum of ``r`` (scaled: observation columns
``0, 1, 2, 4``), which defines the env's future; on a one-decision-per-apex env
(``decision='apex'``) it is ``(y, r, rdot, phi)`` at the apex (columns ``0, 2, 3, 4``:
:data:`lce_jump_env.plant.SECTION_COLUMNS`). Every function takes these columns as ``cols``
(the r-max ones by default). :class:`QPolicy` evaluates ``Q(x, a)`` for every
action level ``a`` and takes the best: a policy in the benchmark's sense (no simulator at run
time; in :mod:`lce_jump_env.control.policies`), whose network is evaluated row by row (:func:`lce_jump_env.control.mlp.mlp_forward`), so that a row
acts the same in a batch of any size. :func:`beat_transitions` gives the training data: every
level's next section state and the apexes of that beat, simulated on copies of the env's batch.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from lce_jump_env.plant import (
    HIST_LEN,
    OBS_CENTER,
    OBS_CLIP,
    OBS_SCALE,
    SECTION_IDX,
    BalloonBatch,
    section_columns,
)

__all__ = ["section_features", "obs_features", "beat_transitions", "q_net"]


def section_features(X: np.ndarray, cols: Sequence[int] = SECTION_IDX) -> np.ndarray:
    """The Q network's input of section states ``X`` (..., 4) (the state's columns ``cols``):
    those columns of the observation as the env writes them (scaled, clipped, float32)."""
    c = list(cols)
    z = np.clip((np.asarray(X, float) - OBS_CENTER[c]) / OBS_SCALE[c], -OBS_CLIP, OBS_CLIP)
    return z.astype(np.float32)


def obs_features(obs: np.ndarray, cols: Sequence[int] = SECTION_IDX) -> np.ndarray:
    """The Q network's input of observations ``(n, obs_dim)``: their section columns ``cols``."""
    o = np.asarray(obs, np.float32)
    if o.ndim != 2 or o.shape[1] < 5:
        raise ValueError(f"observations of shape (n, >= 5) expected, got {o.shape}")
    return o[:, list(cols)]


def beat_transitions(snap: dict[str, np.ndarray], config: Any, levels: np.ndarray,
                     rows: int = 512) -> dict[str, np.ndarray]:
    """Every level's beat (one decision of the env: to the next maximum of ``r``, or to the next
    apex with ``decision='apex'``) from each row of a
    :meth:`~lce_jump_env.plant.BalloonBatch.snapshot`: ``Xn`` (n, L, 4) the next section state
    (the columns of ``config.decision``), ``ok`` (n, L) no numerical failure, ``reward``
    (n, L) the env's reward of the step, ``n_apex`` (n, L) the apexes reached in the beat and
    ``sum_apex`` (n, L) the sum of their heights."""
    cols = section_columns(config.decision, "beat_transitions")
    levels = np.asarray(levels, np.float32)
    L, n = levels.size, len(snap["S"])
    per = max(1, min(rows, n))
    sim = BalloonBatch(per * L, config, parallel=True)
    out = {"Xn": np.empty((n, L, 4)), "ok": np.empty((n, L), bool),
           "reward": np.empty((n, L)), "n_apex": np.empty((n, L), np.int64), "sum_apex": np.empty((n, L))}
    for i0 in range(0, n, per):
        r = np.arange(i0, min(n, i0 + per))
        m = r.size * L
        sim.restore(snap, slice(0, m), np.repeat(r, L))
        n0 = sim.apex_count(slice(0, m)).copy()
        sim.step(np.tile(levels, r.size), slice(0, m))
        new_n = np.minimum(sim.apex_count(slice(0, m)) - n0, HIST_LEN)
        h = sim.recent_apexes(HIST_LEN, slice(0, m))
        new = np.arange(HIST_LEN)[None, :] >= HIST_LEN - new_n[:, None]
        out["Xn"][r] = sim.section_state(slice(0, m), cols).reshape(r.size, L, 4)
        out["ok"][r] = sim.ok[:m].reshape(r.size, L)
        out["reward"][r] = sim.REW[:m].reshape(r.size, L)
        out["n_apex"][r] = new_n.reshape(r.size, L)
        out["sum_apex"][r] = np.where(new, h, 0.0).sum(1).reshape(r.size, L)
    return out


def q_net(hidden: int, n_levels: int, depth: int = 3):
    """The action-value network: 4 section features in, one value per level out (SiLU)."""
    import torch

    layers: list[Any] = []
    width = 4
    for _ in range(depth):
        layers += [torch.nn.Linear(width, hidden), torch.nn.SiLU()]
        width = hidden
    layers.append(torch.nn.Linear(width, n_levels))
    return torch.nn.Sequential(*layers)
