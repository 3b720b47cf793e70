"""Evaluation callbacks: chaos metrics in TensorBoard next to SB3's ``EvalCallback``.

Wiring (what :mod:`agents.train` does)::

    recorder = ChaosRecorder(VecMonitor(eval_venv), seed=EVAL_SEED, period=1, tol=0.05)
    eval_env = VecNormalize(recorder, training=False, norm_reward=False)   # if normalising
    RunEvalCallback(eval_env, callback_after_eval=ChaosMetricsCallback(recorder),
                    callback_on_new_best=SaveBestCallback(best_dir), ...)
    RunCheckpointCallback(save_freq, checkpoint_dir, save_normalizer=True)

:class:`ChaosRecorder` re-seeds the eval env at every evaluation (the same episodes each time,
from seeds kept apart from the training seeds), records the apex heights and actions of each
episode and summarises them with :func:`agents.lib.metrics.episode_metrics`.
:class:`ChaosMetricsCallback` logs the means under ``eval/``. ``EvalCallback`` itself logs
``eval/mean_reward`` and, from ``info["is_success"]``, ``eval/success_rate``;
:class:`RunEvalCallback` is an ``EvalCallback`` whose ``evaluations.npz`` is replaced whole and
which, in a resumed run, goes on from the earlier evaluations. :class:`SaveBestCallback` saves the
best model with its normaliser, :class:`RunCheckpointCallback` the checkpoints with theirs (data
only, ``.npz``). Every file is written by :func:`agents.lib.provenance.atomic_write`: a process
killed while saving leaves the previous file whole.
"""

from __future__ import annotations

import math
import os
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecNormalize

from lce_jump_env.control.normalizer import NPZ_NAME, save_vecnormalize

from .metrics import episode_metrics, strict_json
from .provenance import TMP_SUFFIX, atomic_write

__all__ = ["ChaosRecorder", "ChaosMetricsCallback", "SaveNormalizerCallback", "SaveBestCallback",
           "RunEvalCallback", "RunCheckpointCallback", "EVAL_KEYS", "find_wrapper", "save_together",
           "checkpoints", "zip_steps"]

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


def save_together(model: Any, path: str | Path, normalizer: str | Path | None = None,
                  replay_buffer: str | Path | None = None) -> None:
    """``model.save`` into ``path`` with (when given, and when the env normalises) the
    ``VecNormalize`` statistics of its env in the npz ``normalizer`` and its replay buffer in
    ``replay_buffer``.

    Each file is written whole to a temporary file first (:func:`atomic_write`), and only once
    all are written are they renamed into place, one right after the other and the model last:
    a process killed while saving (the slow part) leaves the previous set, and a model file
    never stands beside an older normaliser.
    """
    from contextlib import ExitStack

    vn = find_wrapper(model.get_env(), VecNormalize) if normalizer is not None else None
    with ExitStack() as stack:  # the renames run as the stack unwinds: the model's last
        model.save(stack.enter_context(atomic_write(path)))
        if replay_buffer is not None:
            model.save_replay_buffer(stack.enter_context(atomic_write(replay_buffer)))
        if vn is not None:
            save_vecnormalize(vn, stack.enter_context(atomic_write(normalizer)))


def zip_steps(path: str | Path) -> int | None:
    """``num_timesteps`` of the SB3 model file ``path``, read from its JSON (nothing unpickled),
    or None when the file is not a whole SB3 zip."""
    import json

    try:
        with zipfile.ZipFile(path) as z:
            return int(json.loads(z.read("data"))["num_timesteps"])
    except Exception:  # noqa: BLE001 - any damage means "not a usable model file"
        return None


#: a checkpoint's model and normaliser names (SB3's ``CheckpointCallback`` names, the normaliser
#: as data)
CKPT_MODEL = "model_{}_steps.zip"
CKPT_NORMALIZER = "model_vecnormalize_{}_steps.npz"


def checkpoints(folder: str | Path, normalized: bool) -> list[tuple[int, Path, Path | None]]:
    """The complete checkpoints in ``folder``, newest first: ``(steps, model, normaliser)``. A
    checkpoint is complete when its model file is a whole SB3 zip and (``normalized``) its
    ``.npz`` normaliser exists (a checkpoint with only SB3's pickled normaliser is left out)."""
    out = []
    for p in Path(folder).glob("model_*_steps.zip"):
        m = re.fullmatch(r"model_(\d+)_steps\.zip", p.name)
        if m is None or zip_steps(p) is None:
            continue
        npz = p.with_name(CKPT_NORMALIZER.format(m.group(1)))
        if normalized and not npz.is_file():
            continue
        out.append((int(m.group(1)), p, npz if normalized else None))
    return sorted(out, key=lambda c: -c[0])


class RunCheckpointCallback(BaseCallback):
    """Every ``save_freq`` calls, save ``model_<steps>_steps.zip`` and (``save_normalizer``) its
    normaliser ``model_vecnormalize_<steps>_steps.npz`` (data only) in ``save_dir``.

    Both are written whole before either is renamed into place, the model last
    (:func:`save_together`), so a checkpoint whose model file exists is complete
    (:func:`checkpoints`): a run killed before its first end-of-segment save resumes from its
    newest one.
    """

    def __init__(self, save_freq: int, save_dir: str | Path, save_normalizer: bool = False,
                 verbose: int = 0):
        super().__init__(verbose)
        self.save_freq = int(save_freq)
        self.save_dir = Path(save_dir)
        self.save_normalizer = save_normalizer

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            n = self.num_timesteps
            save_together(self.model, self.save_dir / CKPT_MODEL.format(n),
                          self.save_dir / CKPT_NORMALIZER.format(n) if self.save_normalizer
                          else None)
        return True


class RunEvalCallback(EvalCallback):
    """SB3's ``EvalCallback`` whose ``evaluations.npz`` is replaced whole at every evaluation, and
    which goes on from the evaluations a resumed run already holds (``resume=True``): they are
    kept in the file, and a new best must beat their best mean reward.

    Pass ``best_model_save_path=None`` and save the best model with :class:`SaveBestCallback`
    (``callback_on_new_best``), which writes it whole.
    """

    def __init__(self, *args: Any, resume: bool = False, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self._npz: Path | None = None
        if self.log_path is not None:
            self._npz = Path(self.log_path + ".npz")
            # np.savez writes here; the whole file is then copied over evaluations.npz
            self.log_path = str(self._npz.with_name(f".{self._npz.stem}{TMP_SUFFIX}"))
            if resume and self._npz.is_file():
                self._continue(self._npz)

    def _continue(self, npz: Path) -> None:
        try:
            with np.load(npz, allow_pickle=False) as z:
                d = {k: z[k] for k in z.files}
        except Exception:  # noqa: BLE001 - an unreadable file: start the list afresh
            return
        res = d.get("results")
        if res is None or res.ndim != 2 or res.shape[1] != self.n_eval_episodes:
            return  # another number of episodes per evaluation: the file starts afresh
        self.evaluations_timesteps = [int(x) for x in d["timesteps"]]
        self.evaluations_results = [list(r) for r in res]
        self.evaluations_length = [list(r) for r in d["ep_lengths"]]
        if "successes" in d:
            self.evaluations_successes = [list(r) for r in d["successes"]]
        if res.size:
            self.best_mean_reward = float(np.max(np.mean(res, axis=1)))

    def _on_step(self) -> bool:
        go = super()._on_step()
        if self._npz is not None:
            tmp = Path(self.log_path + ".npz")
            if tmp.is_file():
                with atomic_write(self._npz) as f:
                    f.write(tmp.read_bytes())
                tmp.unlink()
        return go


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


class SaveBestCallback(BaseCallback):
    """Save the model as ``best_model.zip`` and its normaliser as ``vecnormalize.npz`` in
    ``save_dir``, both replaced whole (:func:`save_together`; use as ``callback_on_new_best``)."""

    def __init__(self, save_dir: str | Path, verbose: int = 0):
        super().__init__(verbose)
        self.save_dir = Path(save_dir)

    def _on_step(self) -> bool:
        save_together(self.model, self.save_dir / "best_model.zip", self.save_dir / NPZ_NAME)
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
            with atomic_write(Path(self.save_dir) / NPZ_NAME) as f:
                save_vecnormalize(vn, f)
        return True
