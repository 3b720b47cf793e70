"""A period-2 policy for plants off the model, without a simulator at run time: steer with the
beat table toward the period-2 region, then hold a constant light and let the plant settle on
its own stable period-2 orbit, trying the next constant of a short list when the returns do not
settle.

Why (issue 25, measured on the selection seeds 50000..): the shipped ``table_period2_cycle``
holds the constant ``a = -0.8`` only where the sensed state lies within ``q < 1`` of the
*model's* period-2 orbit, and steers elsewhere. A plant drawn +-2 % off the model has its own
period-2 orbit, displaced from the model's, so the table keeps steering away from the orbit the
plant would settle on by itself: 21 of 64 +-2 % plants (the constant alone: 27). Most of these
plants do have a stable period-2 orbit under some constant light in ``[-1, -0.6]`` (33 of 40
+-2 % plants, 21 of 40 +-5 % plants reach one from the chaos within 120 beats under the best of
21 constants; which constant differs from plant to plant), so this controller:

1. **steers** as the table does (fvi's lookahead through the beat table, the table's own
   constant where the estimated ``q < hold_q``) until the state comes within ``release_q`` of
   the model's orbit, or (after ``near_after`` decisions of steering) the newest returns
   already repeat every second beat within ``near_tol``, or ``steer_beats`` decisions have
   passed;
2. **holds** the current constant of ``holds`` (first ``-0.8``, the model's stable period-2
   light) for ``settle_beats`` decisions, and keeps holding while the last returns repeat
   every second beat within ``settle_tol`` (``max(|h_n - h_(n-2)|, |h_(n-1) - h_(n-3)|)`` on
   the observation's four newest apex heights) or the state stays within ``release_q`` of the
   model's orbit;
3. otherwise it **moves on** to the next constant of ``holds`` (cyclically) and steers again.

With ``hold_first`` an episode begins in step 2 with the first constant (the chaos of many
plants settles by itself under it; the table's steering from the start changes their path).

Only the observation is read: the section state (filtered by the table's Kalman filter when the
table has a sensor model) and the four newest apex heights. Nothing is simulated and no plant
parameter is known. A row acts the same in a batch of any size (every test is per row).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from lce_jump_env.plant import OBS_CENTER, OBS_SCALE

from .beattable import _OBS_APEX, TableLookahead

__all__ = ["DEFAULTS", "HoldScanLookahead", "check_settings", "describe", "settle_gap"]

#: the settings chosen on the selection seeds 50000 .. 50063 (``python -m agents.scan_table
#: --measure``): see ``configs/table_scan_period2_cycle.yaml``
DEFAULTS: dict[str, Any] = {"release_q": 10.0, "settle_beats": 24, "settle_tol": 0.1,
                            "near_tol": 0.3, "near_after": 30, "steer_beats": 60,
                            "hold_first": False,
                            "holds": [-0.8, -1.0, -0.9, -0.7, -0.6]}
#: the apex slots the settling test reads (h_n, h_(n-1), h_(n-2), h_(n-3))
_N_SLOTS = 4


def settle_gap(obs: np.ndarray) -> np.ndarray:
    """``max(|h_n - h_(n-2)|, |h_(n-1) - h_(n-3)|)`` of each row's four newest apex heights in
    the observation (columns 6 .. 9, unscaled); ``inf`` where a slot is not filled yet (it
    reads exactly 0, the scaled centre)."""
    o = np.asarray(obs)
    if o.ndim != 2 or o.shape[1] < _OBS_APEX + _N_SLOTS:
        raise ValueError(f"observations of shape (n, >= {_OBS_APEX + _N_SLOTS}) with four apex "
                         f"heights expected, got {o.shape}")
    raw = o[:, _OBS_APEX:_OBS_APEX + _N_SLOTS].astype(np.float64)
    h = raw * OBS_SCALE[_OBS_APEX] + OBS_CENTER[_OBS_APEX]
    gap = np.maximum(np.abs(h[:, 0] - h[:, 2]), np.abs(h[:, 1] - h[:, 3]))
    return np.where((raw == 0.0).any(1), np.inf, gap)


def check_settings(block: Any, where: str) -> dict[str, Any]:
    """The ``hold_scan`` block of a ``model.json`` as settings, every value checked (a
    :class:`~lce_jump_env.control.folder.ModelFolderError` that names it)."""
    from .folder import ModelFolderError, check_array, check_float, check_int

    if not isinstance(block, dict):
        raise ModelFolderError(f"{where}: hold_scan must be an object of settings, got "
                               f"{type(block).__name__}")
    unknown = sorted(set(block) - set(DEFAULTS))
    if unknown:
        raise ModelFolderError(f"{where}: hold_scan has unknown settings {unknown}; expected "
                               f"{sorted(DEFAULTS)}")
    b = {**DEFAULTS, **block}
    holds = check_array(b["holds"], f"{where}: hold_scan.holds", (None,), 1.0)
    if not 1 <= holds.size <= 21:
        raise ModelFolderError(f"{where}: hold_scan.holds must list 1 to 21 constant lights in "
                               f"[-1, 1], got {holds.size}")
    return {"release_q": check_float(b["release_q"], f"{where}: hold_scan.release_q", 0.0, 1e6),
            "settle_beats": check_int(b["settle_beats"], f"{where}: hold_scan.settle_beats",
                                      1, 10_000),
            "settle_tol": check_float(b["settle_tol"], f"{where}: hold_scan.settle_tol", 0.0,
                                      10.0, open_low=True),
            "near_tol": check_float(b["near_tol"], f"{where}: hold_scan.near_tol", 0.0, 10.0),
            "near_after": check_int(b["near_after"], f"{where}: hold_scan.near_after", 0,
                                    10_000),
            "steer_beats": check_int(b["steer_beats"], f"{where}: hold_scan.steer_beats", 1,
                                     10_000),
            "hold_first": _check_bool(b["hold_first"], f"{where}: hold_scan.hold_first"),
            "holds": [float(v) for v in holds]}


def _check_bool(v: Any, where: str) -> bool:
    from .folder import ModelFolderError

    if not isinstance(v, bool):
        raise ModelFolderError(f"{where} must be true or false, got {v!r}")
    return v


class HoldScanLookahead(TableLookahead):
    """The batch controller (see the module docstring): the table's lookahead until released,
    then a constant light of ``holds`` while the returns settle, the next one when they do not.

    Per row it keeps ``holding`` (a constant is held), ``since`` (decisions in the current
    phase) and ``which`` (the index of the current constant in ``holds``)."""

    def __init__(self, table: Any, fvi: Any, hold_q: float = 1.0,
                 sensor_noise: float | None = None, *, release_q: float = 10.0,
                 settle_beats: int = 24, settle_tol: float = 0.1, near_tol: float = 0.3,
                 near_after: int = 30, steer_beats: int = 60, hold_first: bool = False,
                 holds: Sequence[float] = (-0.8,)):
        super().__init__(table, fvi, hold_q, sensor_noise)
        if fvi.K is None or np.asarray(fvi.K).ndim != 2:
            raise ValueError("HoldScanLookahead steers toward a period-2 orbit: it needs the fvi "
                             "model of a period-2 table (a gain per orbit state)")
        h = np.asarray(holds, np.float64).reshape(-1)
        if h.size == 0 or not np.isfinite(h).all() or np.abs(h).max() > 1:
            raise ValueError(f"holds must be constant lights in [-1, 1], got {list(holds)}")
        if settle_beats < 1 or steer_beats < 1:
            raise ValueError(f"settle_beats and steer_beats must be at least 1, got "
                             f"{settle_beats}, {steer_beats}")
        self.release_q, self.settle_tol, self.near_tol = (float(release_q), float(settle_tol),
                                                          float(near_tol))
        self.settle_beats, self.steer_beats = int(settle_beats), int(steer_beats)
        self.near_after, self.hold_first = int(near_after), bool(hold_first)
        self.holds = h
        self.reset([])

    def reset(self, seeds: Sequence[int]) -> None:
        super().reset(seeds)
        n = len(seeds)
        self.holding = np.full(n, getattr(self, "hold_first", False))
        self.since = np.zeros(n, np.int64)
        self.which = np.zeros(n, np.int64)

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        fv = self.fvi
        n = len(obs)
        if self.holding.shape[0] != n:
            raise RuntimeError(f"HoldScanLookahead: reset(seeds) for {n} envs must start the "
                               f"episodes (it keeps a phase per env)")
        x = self.estimate(obs)
        a = fv.cands[self.choice(x)].astype(np.float64)
        q = fv.rew.q(x)
        if self.hold_q > 0:
            a = np.where(q < self.hold_q, fv.hold_law(x), a)
        gap = settle_gap(obs)
        self.since += 1
        # a held constant whose returns have not settled after settle_beats, away from the
        # model's orbit (near it the model's own constant brings them back): the next one
        give_up = (self.holding & (self.since > self.settle_beats) & ~(gap < self.settle_tol)
                   & ~(q < self.release_q))
        self.holding &= ~give_up
        self.which[give_up] = (self.which[give_up] + 1) % self.holds.size
        self.since[give_up] = 1
        # steering ends near the model's orbit, where the returns nearly repeat, or after a while
        start = ~self.holding & ((q < self.release_q) | (self.since > self.steer_beats)
                                 | ((gap < self.near_tol) & (self.since > self.near_after)))
        self.holding |= start
        self.since[start] = 1
        a = np.where(self.holding, self.holds[self.which], a)
        if self.filter is not None:
            self.filter.record(a)
        return a[:, None]


def describe(settings: dict[str, Any]) -> str:
    """What the hold-scan adds to the table's description (the policy's loader,
    :class:`lce_jump_env.control.policies.HoldScanTablePolicy`, appends it)."""
    s = settings
    return (f"released within q < {s['release_q']:g} of the model's orbit (or where the returns "
            f"repeat every second beat within {s['near_tol']:g} after {s['near_after']} "
            f"decisions, or after {s['steer_beats']} decisions) to a constant light held while "
            f"the returns settle within {s['settle_tol']:g} (judged after {s['settle_beats']} "
            f"decisions), else the next of {', '.join(f'{v:g}' for v in s['holds'])}"
            f"{'; the first held from the start' if s['hold_first'] else ''}")
