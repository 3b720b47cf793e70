"""Evaluation callbacks: chaos metrics in TensorBoard next to SB3's ``EvalCallback``.

Wiring (what :mod:`agents.train` does)::

    recorder = ChaosRecorder(VecMonitor(eval_venv), seed=EVAL_SEED, period=1, tol=0.05)
    eval_env = VecNormalize(recorder, training=False, norm_reward=False)   # if normalising
    EvalCallback(eval_env, callback_after_eval=ChaosMetricsCallback(recorder),
                 callback_on_new_best=SaveNormalizerCallback(best_dir), ...)

:class:`ChaosRecorder` re-seeds the eval env at every evaluation (the same episodes each time,
from seeds kept apart from the training seeds), records the apex heights and actions of each
episode and summarises them with :func:`agents.lib.metrics.episode_metrics`.
:class:`ChaosMetricsCallback` logs the means under ``eval/``. ``EvalCallback`` itself logs
``eval/mean_reward`` and, from ``info["is_success"]``, ``eval/success_rate``, and saves the best
model.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecNormalize

from .metrics import episode_metrics, strict_json
from lce_jump_env.control.normalizer import NPZ_NAME, save_vecnormalize

__all__ = ["ChaosRecorder", "ChaosMetricsCallback", "SaveNormalizerCallback", "EVAL_KEYS",
           "find_wrapper"]

#: what ChaosMetricsCallback logs (each under ``eval/``)
EVAL_KEYS = ("apex_mean", "apex_std", "apex_max", "period", "periodic_fraction", "return_error",
             "returns_to_stabilise", "zero_one_K", "control_effort")


def find_wrapper(venv: VecEnv, cls: type) -> Any:
    """The first wrapper of type ``cls`` in the ``venv`` stack, or None."""
    while venv is not None:
        if isinstance(venv, cls):
            return venv
        venv = getattr(venv, "venv", None)
    return None


class ChaosRecorder(VecEnvWrapper):
    """Record apex heights and actions per episode of a balloon ``VecEnv``.

    The wrapped env must put ``apex_height`` into the step infos (``info_keys="all"`` of the
    SB3 adapter, or a ``DummyVecEnv`` of single envs). ``seed``: when given, every ``reset()``
    re-seeds the env with it, so each evaluation replays the same episodes. Finished episodes
    are summarised into :attr:`episodes` (a list of metric dicts); :meth:`pop_episodes` takes
    them.
    """

    def __init__(self, venv: VecEnv, seed: int | None = None, period: int = 1, tol: float = 0.05,
                 window: int = 10):
        super().__init__(venv)
        self.seed_ = seed
        self.period, self.tol, self.window = int(period), float(tol), int(window)
        self.episodes: list[dict[str, float]] = []
        self._apex: list[list[float]] = [[] for _ in range(self.num_envs)]
        self._act: list[list[np.ndarray]] = [[] for _ in range(self.num_envs)]
        self._ret = np.zeros(self.num_envs)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        if self.seed_ is not None:
            self.venv.seed(self.seed_)
        for i in range(self.num_envs):
            self._apex[i].clear()
            self._act[i].clear()
        self._ret[:] = 0.0
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)
        self.venv.step_async(actions)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._ret += rewards
        for i, info in enumerate(infos):
            if "apex_height" in info:
                self._apex[i].append(float(info["apex_height"]))
            self._act[i].append(np.asarray(self._actions[i], dtype=float).reshape(-1))
            if dones[i]:
                m = episode_metrics(self._apex[i], np.concatenate(self._act[i]),
                                    period=self.period, tol=self.tol, window=self.window,
                                    episode_return=float(self._ret[i]),
                                    success=info.get("is_success"))
                self.episodes.append(m)
                self._apex[i].clear()
                self._act[i].clear()
                self._ret[i] = 0.0
        return obs, rewards, dones, infos

    def pop_episodes(self) -> list[dict[str, float]]:
        out, self.episodes = self.episodes, []
        return out


def _nanmean(x: list[float]) -> float:
    v = np.asarray(x, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else math.nan


class ChaosMetricsCallback(BaseCallback):
    """Log the chaos metrics of the last evaluation under ``eval/`` (keys :data:`EVAL_KEYS`).

    Use as ``EvalCallback(..., callback_after_eval=ChaosMetricsCallback(recorder))``;
    ``recorder`` defaults to the :class:`ChaosRecorder` found in the parent's eval env.
    ``returns_to_stabilise`` is averaged over the stabilised episodes only (NaN when none).
    ``log_path``: also append each evaluation's values as a JSON line to this file.
    """

    def __init__(self, recorder: ChaosRecorder | None = None, log_path: str | None = None,
                 verbose: int = 0):
        super().__init__(verbose)
        self.recorder = recorder
        self.log_path = log_path
        self.last: dict[str, float] = {}

    def _on_step(self) -> bool:
        rec = self.recorder
        if rec is None and self.parent is not None:
            rec = self.recorder = find_wrapper(self.parent.eval_env, ChaosRecorder)
        if rec is None:
            raise RuntimeError("ChaosMetricsCallback: no ChaosRecorder in the eval env")
        eps = rec.pop_episodes()
        if not eps:
            return True
        col = {k: [e[k] for e in eps] for k in eps[0]}
        vals = {
            "apex_mean": _nanmean(col["apex_mean"]),
            "apex_std": _nanmean(col["apex_std"]),
            "apex_max": _nanmean(col["apex_max"]),
            "period": _nanmean(col["period"]),
            "periodic_fraction": float(np.mean(np.asarray(col["period"]) > 0)),
            "return_error": _nanmean(col["return_error"]),
            "returns_to_stabilise": _nanmean(col["returns_to_stabilise"]),
            "zero_one_K": _nanmean(col["zero_one_K"]),
            "control_effort": _nanmean(col["control_effort"]),
        }
        for k, v in vals.items():
            self.logger.record(f"eval/{k}", v)
        self.last = vals
        if self.log_path is not None:
            os.makedirs(os.path.dirname(self.log_path) or ".", exist_ok=True)
            with open(self.log_path, "a") as f:
                # strict JSON: a metric without data (NaN) is written as null
                f.write(strict_json({"timesteps": int(self.num_timesteps), "n_episodes": len(eps),
                                     **vals}) + "\n")
        if self.verbose:
            print("chaos metrics: " + ", ".join(f"{k}={v:.3g}" for k, v in vals.items()))
        self.logger.dump(self.num_timesteps)
        return True


class SaveNormalizerCallback(BaseCallback):
    """Save the training env's ``VecNormalize`` statistics as ``vecnormalize.npz`` (data only,
    :mod:`lce_jump_env.control.normalizer`) in ``save_dir`` (use as ``callback_on_new_best``, beside
    ``best_model.zip``)."""

    def __init__(self, save_dir: str, verbose: int = 0):
        super().__init__(verbose)
        self.save_dir = save_dir

    def _on_step(self) -> bool:
        vn = find_wrapper(self.model.get_env(), VecNormalize)
        if vn is not None:
            save_vecnormalize(vn, os.path.join(self.save_dir, NPZ_NAME))
        return True
