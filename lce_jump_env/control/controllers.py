"""Classical chaos controllers and a trained-policy adapter, all acting through the env's action.

Every controller maps the observation and the step ``info`` to an action in [-1, 1]
(``I = I_nom + intensity_band * a``). Controllers that act once per return watch
``info["apex_height"]`` (present in the step in which a jump reached its top) and hold their
action until the next apex.

- :class:`Constant`: a fixed action (``Constant(0)`` is the uncontrolled balloon).
- :class:`RandomController`: uniform random actions.
- :class:`DelayedFeedback`: Pyragas delayed feedback on the return map of apex heights,
  ``a_n = K (h_(n-k) - h_n)``; it vanishes on any period-``k`` orbit.
- :class:`OGYController`: OGY-style control on a linearised return map of the apex heights in
  delay coordinates, fitted from data (:func:`fit_return_map`); it acts only when the state is
  within ``window`` of the fixed point and the needed action is within the band.

:func:`rollout` runs a batch of controllers on the vector env on fixed seeds and records each
episode's apex heights, actions and return.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from lce_jump_env.plant import OBS_CENTER, OBS_SCALE, plant_of

from .batch import Batch  # noqa: F401 - public here too
from .lqr import dlqr  # noqa: F401 - re-exported for older imports
from .section import SectionModel, section_model  # noqa: F401 - public here too

__all__ = ["Constant", "RandomController", "DelayedFeedback", "ReturnMap", "fit_return_map",
           "OGYController", "Batch", "rollout", "policy_info", "policy_infos", "POLICY_INFO_KEYS", "Episode", "collect_returns"]


class Constant:
    """Hold the action ``a`` (``Constant(0.0)`` is the uncontrolled balloon)."""

    def __init__(self, a: float = 0.0, act_dim: int = 1):
        if not math.isfinite(a) or abs(a) > 1:
            raise ValueError(f"a constant action must lie in [-1, 1], got {a!r}")
        self.a = np.full(act_dim, float(a))

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        return self.a.copy()


class RandomController:
    """Uniform random actions in [-1, 1] (seeded by :meth:`reset`)."""

    def __init__(self, act_dim: int = 1):
        self.act_dim = act_dim
        self.rng = np.random.default_rng(0)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, self.act_dim)


class DelayedFeedback:
    """Pyragas delayed feedback on the apex return map: ``a_n = clip(K (h_(n-k) - h_n))``.

    Updated at every apex ``h_n`` and held until the next one. On a period-``k`` orbit
    ``h_n = h_(n-k)``, so the control vanishes and leaves the orbit alone; away from it, it
    pushes the returns towards each other.
    """

    def __init__(self, gain: float, period: int = 1):
        if not math.isfinite(gain):
            raise ValueError(f"gain must be finite, got {gain!r}")
        if period < 1:
            raise ValueError(f"period must be >= 1, got {period!r}")
        self.gain, self.period = float(gain), int(period)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self.h: list[float] = []
        self.a = 0.0

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if "apex_height" in info:
            self.h.append(float(info["apex_height"]))
            if len(self.h) > self.period:
                self.a = float(np.clip(self.gain * (self.h[-1 - self.period] - self.h[-1]), -1, 1))
        return np.array([self.a])


@dataclass(frozen=True)
class ReturnMap:
    """A linearised return map in delay coordinates around its fixed point ``h_star``::

        h_(n+1) - h* = sum_j a_j (h_(n-j) - h*) + g u_n + g_prev u_(n-1)

    ``u_n`` is the action held from apex ``n`` to apex ``n+1``. ``resid`` is the RMS residual
    of the fit, ``n_points`` the data it used.
    """

    h_star: float
    a: tuple[float, ...]
    g: float
    g_prev: float
    resid: float
    n_points: int

    @property
    def m(self) -> int:
        return len(self.a)


def fit_return_map(seqs_h: Sequence[Sequence[float]], seqs_u: Sequence[Sequence[float]], *,
                   m: int = 1, center: float | None = None, radius: float = 0.5,
                   n_iter: int = 5) -> ReturnMap:
    """Fit a :class:`ReturnMap` by least squares on the points within ``radius`` of the fixed
    point, iterating the fixed point ``h* = c / (1 - sum a)`` from ``center``.

    ``seqs_h[i]`` are the apex heights of episode ``i``, ``seqs_u[i][n]`` the action held after
    apex ``n``. Raises ``ValueError`` when too few points lie near the fixed point.
    """
    rows = []
    for h, u in zip(seqs_h, seqs_u):
        h, u = np.asarray(h, float), np.asarray(u, float)
        for n in range(max(m - 1, 1), min(len(h), len(u)) - 1):
            rows.append(np.r_[h[n - m + 1:n + 1][::-1], u[n], u[n - 1], h[n + 1]])
    if not rows:
        raise ValueError("fit_return_map: no return data")
    R = np.array(rows)
    hs = float(np.median(R[:, 0]) if center is None else center)
    for _ in range(n_iter):
        sel = np.all(np.abs(R[:, :m] - hs) < radius, axis=1) & (np.abs(R[:, -1] - hs) < 3 * radius)
        if sel.sum() < 4 * (m + 3):
            raise ValueError(f"fit_return_map: only {int(sel.sum())} points within {radius} "
                             f"of h* = {hs:.4g}")
        Z = np.column_stack([np.ones(sel.sum()), R[sel, :m] - hs, R[sel, m:m + 2]])
        y = R[sel, -1] - hs
        coef, *_ = np.linalg.lstsq(Z, y, rcond=None)
        s = 1.0 - coef[1:m + 1].sum()
        if abs(s) < 1e-9:
            break
        hs = hs + coef[0] / s
    resid = float(np.sqrt(np.mean((y - Z @ coef) ** 2)))
    return ReturnMap(h_star=float(hs), a=tuple(float(x) for x in coef[1:m + 1]), g=float(coef[m + 1]),
                     g_prev=float(coef[m + 2]), resid=resid, n_points=int(sel.sum()))


class OGYController:
    """OGY-style control once per return on a linearised apex return map.

    At each apex, with the deviations ``e_j = h_(n-j) - h*`` (``j < m``): if all ``|e_j| <
    window``, the deadbeat action ``u = -(sum a_j e_j + g_prev u_prev) / g`` that puts the next
    return on the fixed point is applied when ``|u| <= u_max``; otherwise the controller waits
    with ``u = 0`` for the chaotic orbit to come close (OGY's small-perturbation principle).
    """

    def __init__(self, model: ReturnMap, window: float = 0.3, u_max: float = 1.0):
        if model.g == 0:
            raise ValueError("OGYController: the fitted map has no control gain (g = 0)")
        self.model, self.window, self.u_max = model, float(window), float(u_max)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self.h: list[float] = []
        self.u = 0.0
        self.n_active = 0

    def control(self, history: Sequence[float], u_prev: float) -> float:
        """The action after the newest return of ``history`` (0 when not engaged)."""
        mdl = self.model
        if len(history) < mdl.m:
            return 0.0
        e = np.asarray(history[-mdl.m:][::-1], float) - mdl.h_star
        if np.any(np.abs(e) >= self.window):
            return 0.0
        u = -(float(np.dot(mdl.a, e)) + mdl.g_prev * u_prev) / mdl.g
        return u if abs(u) <= self.u_max else 0.0

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if "apex_height" in info:
            self.h.append(float(info["apex_height"]))
            self.u = self.control(self.h, self.u)
            self.n_active += self.u != 0.0
        return np.array([self.u])


@dataclass
class Episode:
    """What :func:`rollout` records of one episode."""

    seed: int
    apex: np.ndarray
    apex_t: np.ndarray
    actions: np.ndarray
    t: np.ndarray
    y: np.ndarray
    ret: float
    success: bool | None
    sim_failed: bool


def row_info(info: dict[str, Any], i: int) -> dict[str, Any]:
    out = {}
    for k, v in info.items():
        if k.startswith("_"):
            continue
        mask = info.get("_" + k)
        if mask is None or mask[i]:
            out[k] = v[i]
    return out


#: the ``info`` keys a policy may read (what its sensors and its own clock tell it): the time,
#: the apexes of the step (an event trigger), the coating flag (a photodiode's switch) and the
#: sensed ``apex_height``; the rest of the env's ``info`` (the true apex height, the reward
#: terms, ``is_success``, the episode metrics, the contact, the plant's actual intensity) is
#: ground truth, kept for the evaluation and the planners
POLICY_INFO_KEYS = ("t", "n_apexes", "lit")


def policy_info(info: dict[str, Any], sensed_apex: float) -> dict[str, Any]:
    """What a policy is handed of one env's step ``info`` (a single env's dict): the keys of
    :data:`POLICY_INFO_KEYS` and, in a step that reached an apex, ``apex_height`` as the sensor
    read it (``sensed_apex``: :meth:`lce_jump_env.plant.BalloonBatch.sensed_apexes`, the truth
    without ``obs_noise``)."""
    out = {k: info[k] for k in POLICY_INFO_KEYS if k in info}
    if "apex_height" in info:
        out["apex_height"] = float(sensed_apex)
    return out


def policy_infos(info: dict[str, Any], plant: Any) -> list[dict[str, Any]]:
    """:func:`policy_info` of every env of a vector env's ``info`` (``plant`` its batch)."""
    h = plant.sensed_apexes()
    return [policy_info(row_info(info, i), h[i]) for i in range(plant.n)]


def rollout(env_id: str, controller: Any, seed: int, n: int, env_kwargs: dict[str, Any] | None = None,
            max_steps: int | None = None) -> list[Episode]:
    """Run one episode on each of ``n`` envs (seeds ``seed .. seed + n - 1``) under
    ``controller`` (an object with ``reset(seeds)`` and ``act_batch(obs, infos)``). The
    controller is handed :func:`policy_infos` (no ground truth), a planner (one with
    ``attach``, which reads the simulator) the env's full info."""
    import gymnasium as gym

    spec = gym.spec(env_id)
    steps = int(max_steps or spec.max_episode_steps)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        **(env_kwargs or {}))
    seeds = list(range(seed, seed + n))
    obs, info = venv.reset(seed=seed)
    if hasattr(controller, "attach"):  # model-based controllers plan on the env's own core
        controller.attach(venv)
    controller.reset(seeds)
    plant = plant_of(venv)
    infos = [row_info(info, i) for i in range(n)]
    planner = hasattr(controller, "attach")
    seen = infos if planner else policy_infos(info, plant)
    alive = np.ones(n, bool)
    H: list[list[float]] = [[] for _ in range(n)]
    HT: list[list[float]] = [[] for _ in range(n)]
    A, T, Y = [], [], []
    ret = np.zeros(n)
    succ: list[bool | None] = [None] * n
    failed = np.zeros(n, bool)
    for _ in range(steps):
        a = np.clip(controller.act_batch(obs, seen), -1, 1).reshape(n, -1)
        obs, r, term, trunc, info = venv.step(a.astype(np.float32))
        infos = [row_info(info, i) for i in range(n)]
        seen = infos if planner else policy_infos(info, plant)
        ret += np.where(alive, r, 0.0)
        A.append(a[:, 0].copy())
        T.append([inf.get("t", np.nan) for inf in infos])
        Y.append(obs[:, 0] * OBS_SCALE[0] + OBS_CENTER[0])
        for i in np.flatnonzero(alive):
            inf = infos[i]
            if "apex_height" in inf:
                H[i].append(float(inf["apex_height"]))
                HT[i].append(float(inf["t"]))
            if "is_success" in inf:
                succ[i] = bool(inf["is_success"])
            if term[i] or trunc[i]:
                alive[i] = False
                failed[i] = bool(inf.get("sim_failed", False))
        if not alive.any():
            break
    venv.close()
    A, T, Y = np.array(A), np.array(T), np.array(Y)
    return [Episode(seed=s, apex=np.array(H[i]), apex_t=np.array(HT[i]), actions=A[:, i],
                    t=T[:, i], y=Y[:, i], ret=float(ret[i]), success=succ[i],
                    sim_failed=bool(failed[i])) for i, s in enumerate(seeds)]


class _ReturnRandom:
    """Random action ``U(-amp, amp)`` drawn at every apex and held (for fitting return maps)."""

    def __init__(self, amp: float):
        self.amp = amp
        self.reset(0)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        self.u = 0.0

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if "apex_height" in info:
            self.u = float(self.rng.uniform(-self.amp, self.amp))
        return np.array([self.u])


def collect_returns(env_id: str, seed: int, n: int, amp: float = 0.3,
                    env_kwargs: dict[str, Any] | None = None
                    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Apex heights and the actions held after each apex, under random per-return actions
    of amplitude ``amp``: the data :func:`fit_return_map` takes."""
    eps = rollout(env_id, Batch(lambda: _ReturnRandom(amp), n), seed, n, env_kwargs)
    seqs_h, seqs_u = [], []
    for e in eps:
        # the action held after apex k is the one of the step after the apex was reported
        idx = np.searchsorted(e.t, e.apex_t) + 1
        ok = idx < e.actions.size
        seqs_h.append(e.apex[ok])
        seqs_u.append(e.actions[idx[ok]])
    return seqs_h, seqs_u


# ----------------------------------------------------------------------------------------------
# OGY on the full section map
# ----------------------------------------------------------------------------------------------


class SectionOGY:
    """OGY on the full section map: ``u = -K (x - x*)`` at every maximum of ``r`` (or apex,
    with a model of ``decision="apex"``) while ``|u| <= window``, else the nominal light (wait
    for the chaos to come close). For envs that decide on the model's section (their
    observations are the section states)."""

    def __init__(self, model: SectionModel, window: float = 1.0):
        self.model, self.window = model, float(window)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self.n_active = 0

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        o = np.asarray(obs, float)
        c = list(self.model.cols)
        x = o[c] * OBS_SCALE[c] + OBS_CENTER[c]
        u = -float(self.model.K @ (x - self.model.x_star))
        if abs(u) > self.window:
            return np.array([0.0])
        self.n_active += 1
        return np.array([max(-1.0, min(1.0, u))])
