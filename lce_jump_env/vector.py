"""Batched envs over one numba core: a Gymnasium ``VectorEnv`` and a Stable-Baselines3 ``VecEnv``.

Both step every env of the batch in one call of :func:`lce_jump_env.physics.batch_run`
(``prange`` over the cores), resets included, and both give the same trajectories as the single
:class:`~lce_jump_env.env.LCEBalloonJumpEnv` seeded with ``seed + i``.

- :class:`LCEBalloonJumpVectorEnv`: ``gymnasium.make_vec("LCEBalloonJump-v0", num_envs=N,
  vectorization_mode="vector_entry_point")``. Autoreset ``NEXT_STEP`` by default (Gymnasium's
  convention: the step after an episode ends resets that env, ignores its action and returns
  reward 0); ``SAME_STEP`` (``info["final_obs"]``, ``info["final_info"]``) and ``DISABLED``
  (``reset(options={"reset_mask": mask})``) on request. ``info`` is a dict of arrays with
  ``_key`` masks, as ``SyncVectorEnv`` builds it.
- ``SB3VecEnv`` (or :func:`make_sb3_vec_env`): a ``stable_baselines3`` ``VecEnv``; it resets
  an env in the step its episode ends and puts ``terminal_observation`` and
  ``TimeLimit.truncated`` into that env's info. Stable-Baselines3 is imported only when this
  class is first used.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import physics as K
from .env import EnvSettings
from .plant import BalloonBatch
from .params import BalloonParams, as_options, as_real_array

__all__ = ["LCEBalloonJumpVectorEnv", "make_sb3_vec_env", "SB3VecEnv"]


class _Batch:
    """What both front ends share: the core, per-env RNGs and nominal parameters, episode steps."""

    def __init__(self, num_envs: int, max_episode_steps: int | None,
                 params: Any = None, parallel: bool | None = None, episode_k01: bool = False,
                 **kwargs: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if max_episode_steps is not None and (
                isinstance(max_episode_steps, bool)
                or not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be a positive integer or None, "
                             f"got {max_episode_steps!r}")
        self.num_envs = n = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        EnvSettings.check_names(kwargs, "the balloon vector env")
        per_env = isinstance(params, Sequence) and not isinstance(params, (str, BalloonParams))
        self.settings = EnvSettings.from_kwargs(params=None if per_env else params, **kwargs)
        if per_env:
            if len(params) != n:
                raise ValueError(f"params: got {len(params)} parameter sets for {n} envs")
            self.nominal = [self._check_nominal(self._as_nominal(p)) for p in params]
        else:
            self.nominal = [self.settings.params] * n
        self.core = BalloonBatch(n, self.settings, parallel)
        for i, p in enumerate(self.nominal):
            self.core.PB[i] = self.core.P[i] = p.as_array()
        self.episode_k01 = bool(episode_k01)
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.steps = np.zeros(n, dtype=np.int64)
        self.has_reset = np.zeros(n, dtype=bool)

    def _as_nominal(self, p: Any) -> BalloonParams:
        if isinstance(p, BalloonParams):
            return p
        if isinstance(p, Mapping) or p is None:
            return self.settings.params.replace(**dict(p or {}))
        raise TypeError(f"a parameter set must be a BalloonParams or a mapping, got {p!r}")

    def _check_nominal(self, p: BalloonParams) -> BalloonParams:
        return self.settings.check_nominal(p)

    def set_params(self, params: Any, indices: Iterable[int] | None = None) -> None:
        """Set the nominal parameters of some envs from their next reset on."""
        for i in self.indices(indices):
            base = self.nominal[i]
            p = params if isinstance(params, BalloonParams) else base.replace(**dict(params))
            self.nominal[i] = self._check_nominal(p)

    def indices(self, indices: Iterable[int] | int | None) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        out = [int(indices)] if isinstance(indices, (int, np.integer)) else [int(i) for i in indices]
        if any(not 0 <= i < self.num_envs for i in out):
            raise IndexError(f"env indices {out} out of range: this vector env has {self.num_envs} envs, 0..{self.num_envs - 1}")
        return out

    def seed_envs(self, seeds: Sequence[int | None]) -> None:
        for i, sd in enumerate(seeds):
            if sd is not None or self.rngs[i] is None:
                self.rngs[i] = seeding.np_random(sd)[0]

    def stage_resets(self, idx: Iterable[int], options: Sequence[Mapping[str, Any] | None]
                     ) -> None:
        core = self.core
        for i, opt in zip(idx, options):
            if self.rngs[i] is None:
                self.rngs[i] = seeding.np_random(None)[0]
            s, pa, w = self.settings.draw_start(self.rngs[i], opt, self.nominal[i])
            core.set_start(i, s, pa, w, self.settings.sensor_rng(self.rngs[i]))
            core.JOB[i] = K.RESET
            self.steps[i] = 0
            self.has_reset[i] = True

    def check_actions(self, actions: Any) -> np.ndarray:
        a = as_real_array(actions, "actions")
        shape = (self.num_envs, self.settings.act_dim)
        if a.shape != shape:
            if a.size != shape[0] * shape[1]:
                raise ValueError(f"actions must have shape {shape}, got {a.shape}")
            a = a.reshape(shape)
        if not np.isfinite(a).all():
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1)).tolist()
            raise ValueError(f"actions must be finite; envs {bad} got NaN or inf")
        return a

    def run(self, reset_idx: Sequence[int]) -> None:
        self.core.run()
        if len(reset_idx):
            self.core.reset_failed(reset_idx)

    def outcome(self, stepped: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(terminated, truncated)`` of the envs stepped in the last call."""
        self.steps[stepped] += 1
        terminated = stepped & (self.core.DIAG[:, K.D_STATUS] != K.OK)
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=bool)
        else:
            truncated = stepped & ~terminated & (self.steps >= self.max_episode_steps)
        return terminated, truncated

    def k01(self, idx: Iterable[int]) -> np.ndarray:
        """The 0-1 test K of the episodes of the envs ``idx`` (NaN elsewhere)."""
        K01 = np.full(self.num_envs, math.nan)
        for i in idx:
            K01[i] = self.core.episode_metrics(i)["K"]
        return K01

    def frames(self, width: int, height: int) -> tuple[np.ndarray, ...]:
        from .render import draw_frame

        c = self.core
        return tuple(draw_frame(c.S[i], c.P[i], bool(c.M[i, 0]), width=width, height=height,
                                t=float(c.T[i])) for i in range(self.num_envs))


def _info_arrays(core: BalloonBatch, stepped: np.ndarray, reset: np.ndarray,
                 failed: np.ndarray) -> dict[str, Any]:
    """The Gymnasium vector info: the single envs' info keys as arrays with ``_key`` masks.

    Entries an env does not have are 0 (None for strings) and masked out, as ``SyncVectorEnv``
    leaves them; keys no env has are left out. Every array is new (rows of fresh blocks).
    """
    n = core.n
    Dt = core.DIAG.T.copy()  # one fresh block; its rows become the info arrays
    info: dict[str, Any] = {}
    some = stepped | reset
    every = bool(some.all())
    all_stepped = bool(stepped.all())
    ones = np.ones((16, n), dtype=bool)
    used = [0]

    def put(key: str, values: np.ndarray, mask: np.ndarray, full: bool) -> None:
        if full:  # the common case: every env has the key
            info[key] = values
            info["_" + key] = ones[used[0]]
            used[0] += 1
        elif mask.any():
            info[key] = _masked(values, mask)
            info["_" + key] = mask.copy()

    put("t", Dt[K.D_T], some, every)
    put("in_contact", Dt[K.D_CONTACT] != 0, some, every)
    put("lit", Dt[K.D_LIT] != 0, some, every)
    put("intensity", Dt[K.D_I], some, every)
    put("painting_radius", Dt[K.D_RP], some, every)
    if not stepped.any():
        return info
    napex = Dt[K.D_NAPEX].astype(np.int64)
    put("n_apexes", napex, stepped, all_stepped)
    Tt = core.TERMS.T.copy()
    for j, name in enumerate(core.settings.task.term_names):
        put(name, Tt[j], stepped, all_stepped)
    had = stepped & (napex > 0)
    put("apex_height", Dt[K.D_APEX], had, False)
    err = Dt[K.D_ERR]
    put("return_error", err, had & ~np.isnan(err), False)
    if core.settings.task.has_success:
        put("is_success", Dt[K.D_SUCCESS] == 1.0, stepped, all_stepped)
    Ct = core.CNT.T.copy()
    nep = Ct[K.K_NEP]
    mean_h = core.ACC[:, K.A_SUM_H] / np.maximum(nep, 1)
    put("episode_mean_apex_height", mean_h, stepped, all_stepped)
    put("episode_n_apexes", nep, stepped, all_stepped)
    put("episode_period", Ct[K.K_PERIOD], stepped, all_stepped)
    if failed.any():
        put("sim_failed", failed.copy(), failed, False)
        status = np.full(n, None, dtype=object)
        for i in np.flatnonzero(failed):
            status[i] = K.STATUS_NAMES[int(Dt[K.D_STATUS, i])]
        info["sim_status"] = status
        info["_sim_status"] = failed.copy()
    return info


def _masked(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``values`` where ``mask``, else the zero (or None) that ``SyncVectorEnv`` leaves."""
    if values.dtype == object:
        return np.where(mask, values, None)
    return np.where(mask, values, np.zeros((), dtype=values.dtype))


def _merge_infos(step_info: dict[str, Any], reset_info: dict[str, Any], done: np.ndarray
                 ) -> dict[str, Any]:
    """SAME_STEP info: the reset info for the envs that just ended, the step info elsewhere."""
    out: dict[str, Any] = {}
    keys = [k for k in step_info if not k.startswith("_")]
    keys += [k for k in reset_info if not k.startswith("_") and k not in step_info]
    for key in keys:
        sm = step_info.get("_" + key, np.zeros_like(done)) & ~done
        rm = reset_info.get("_" + key, np.zeros_like(done)) & done
        mask = sm | rm
        if not mask.any():
            continue
        if key in step_info and key in reset_info:
            values = np.where(done, reset_info[key], step_info[key])
        else:
            values = step_info[key] if key in step_info else reset_info[key]
        out[key] = _masked(values, mask)
        out["_" + key] = mask
    return out


class LCEBalloonJumpVectorEnv(VectorEnv):
    """``num_envs`` LCE balloons stepped together in one numba call across the cores.

    Takes every keyword of :class:`~lce_jump_env.env.LCEBalloonJumpEnv`, plus:

    Parameters
    ----------
    num_envs : int
        Number of envs.
    max_episode_steps : int or None
        Truncation after this many steps (``gymnasium.make_vec`` passes the registration's).
    params : mapping, BalloonParams or sequence of them
        Nominal parameters shared by all envs, or one set per env.
    autoreset_mode : AutoresetMode or str
        ``NEXT_STEP`` (default), ``SAME_STEP`` or ``DISABLED``.
    parallel : bool or None
        Spread the envs over the cores (default: when ``num_envs >= 8``). Results are the same
        either way.
    episode_k01 : bool
        Add ``episode_K``, the 0-1 test of the episode's apex heights, to the info of the step
        that ends it (a few milliseconds per episode).

    Seeding: ``reset(seed=s)`` seeds env ``i`` with ``s + i`` (a list seeds each env), exactly as
    ``SyncVectorEnv`` seeds its single envs, so env ``i`` reproduces
    ``LCEBalloonJumpEnv().reset(seed=s + i)`` step for step. ``options`` may hold ``"state"``
    (one state or one per env), ``"params"`` (one mapping or one per env), ``"warmup"`` and
    ``"reset_mask"``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30,
                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None,
                 render_mode: str | None = None, autoreset_mode: AutoresetMode | str =
                 AutoresetMode.NEXT_STEP, params: Any = None, parallel: bool | None = None,
                 render_width: int = 256, render_height: int = 256, **kwargs: Any):
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"unknown autoreset_mode {autoreset_mode!r}; expected one of "
                             f"{[m.value for m in AutoresetMode]}") from None
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        self._b = _Batch(num_envs, max_episode_steps, params=params, parallel=parallel, **kwargs)
        self.num_envs = self._b.num_envs
        self.autoreset_mode = mode
        self.metadata = dict(type(self).metadata, autoreset_mode=mode)
        self.render_mode = render_mode
        self.render_width = int(render_width)
        self.render_height = int(render_height)
        self.max_episode_steps = self._b.max_episode_steps
        self.single_observation_space, self.single_action_space = self._b.settings.single_spaces()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._prev_done = np.zeros(self.num_envs, dtype=bool)

    @property
    def settings(self) -> EnvSettings:
        return self._b.settings

    @property
    def core(self) -> BalloonBatch:
        """The batched state (read-only use: ``core.S`` states, ``core.PB`` parameters, ...)."""
        return self._b.core

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        b = self._b
        n = self.num_envs
        if isinstance(seed, (int, np.integer)):
            super().reset(seed=int(seed))
            seeds: list[int | None] = [int(seed) + i for i in range(n)]
        elif seed is None:
            seeds = [None] * n
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"got {len(seeds)} seeds for {n} envs")
        opts = as_options(options)
        mask = opts.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(n, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},) "
                                 f"with at least one True")
        idx = np.flatnonzero(mask).tolist()
        b.seed_envs([seeds[i] if mask[i] else None for i in range(n)])
        b.core.JOB[:] = K.SKIP
        b.stage_resets(idx, [self._env_options(opts, i) for i in idx])
        b.run(idx)
        self._prev_done[mask] = False
        info = _info_arrays(b.core, np.zeros(n, dtype=bool), mask, np.zeros(n, dtype=bool))
        return b.core.OBS.copy(), info

    def _env_options(self, opts: Mapping[str, Any], i: int) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, v in opts.items():
            if key == "state" and v is not None and np.ndim(v) == 2:
                out[key] = np.asarray(v)[i]
            elif key == "params" and isinstance(v, Sequence) and not isinstance(v, (str, BalloonParams)):
                out[key] = v[i]
            else:
                out[key] = v
        return out

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        b = self._b
        if not b.has_reset.all():
            raise RuntimeError("call reset() before step()")
        a = b.check_actions(actions)
        core = b.core
        core.A[:] = a
        mode = self.autoreset_mode
        if mode == AutoresetMode.NEXT_STEP:
            reset = self._prev_done.copy()
        else:
            if mode == AutoresetMode.DISABLED and self._prev_done.any():
                raise RuntimeError(f"envs {np.flatnonzero(self._prev_done).tolist()} have ended; "
                                   f"reset them with options={{'reset_mask': mask}} first")
            reset = np.zeros(self.num_envs, dtype=bool)
        stepped = ~reset
        core.JOB[:] = K.STEP
        idx = np.flatnonzero(reset).tolist()
        if idx:
            b.stage_resets(idx, [None] * len(idx))
        b.run(idx)
        terminated, truncated = b.outcome(stepped)
        obs = core.OBS.copy()
        rewards = np.where(stepped, core.REW, 0.0)
        info = _info_arrays(core, stepped, reset, terminated)
        done = terminated | truncated
        if b.episode_k01 and done.any():
            info["episode_K"] = b.k01(np.flatnonzero(done))
            info["_episode_K"] = done.copy()
        if mode == AutoresetMode.SAME_STEP and done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = obs[i].copy()
            di = np.flatnonzero(done).tolist()
            core.JOB[:] = K.SKIP
            b.stage_resets(di, [None] * len(di))
            b.run(di)
            obs[done] = core.OBS[done]
            reset_info = _info_arrays(core, np.zeros_like(done), done, np.zeros_like(done))
            final_info = {k: _masked(v, info["_" + k] & done)
                          for k, v in info.items() if not k.startswith("_")}
            final_info.update({"_" + k: info["_" + k] & done for k in list(final_info)})
            info = _merge_infos(info, reset_info, done)
            info["final_obs"] = final_obs
            info["_final_obs"] = done.copy()
            info["final_info"] = final_info
            info["_final_info"] = done.copy()
        self._prev_done = done
        return obs, rewards, terminated, truncated, info

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            return None
        return self._b.frames(self.render_width, self.render_height)

    def set_params(self, params: Any, indices: Iterable[int] | None = None) -> None:
        """Set the nominal parameters of some envs (all by default) from their next reset on."""
        self._b.set_params(params, indices)

    def get_params(self) -> list[BalloonParams]:
        """The nominal parameters of each env's current episode."""
        return [BalloonParams(*row) for row in self._b.core.PB.tolist()]

    def episode_metrics(self, i: int) -> dict[str, Any]:
        """Metrics of env ``i``'s episode so far (see ``LCEBalloonJumpEnv.episode_metrics``)."""
        return self._b.core.episode_metrics(i)


# ------------------------------------------------------------------------------------------
# Stable-Baselines3
# ------------------------------------------------------------------------------------------
_SB3_CLASS: type | None = None


def _sb3_class() -> type:
    """Build the SB3 ``VecEnv`` subclass on first use (SB3 is an optional dependency)."""
    global _SB3_CLASS
    if _SB3_CLASS is not None:
        return _SB3_CLASS
    try:
        from stable_baselines3.common.vec_env.base_vec_env import VecEnv
    except ImportError as e:  # pragma: no cover - depends on the installation
        raise ImportError("the SB3 adapter needs stable-baselines3: pip install "
                          "'lce_jump_env[train]'") from e

    class SB3VecEnv(VecEnv):
        """A Stable-Baselines3 ``VecEnv`` of ``num_envs`` balloons on the batched numba core.

        Takes the keywords of :class:`LCEBalloonJumpVectorEnv` (except ``autoreset_mode``:
        SB3 resets an env in the step its episode ends). The step infos are empty dicts except
        at the end of an episode, where they hold ``terminal_observation``,
        ``TimeLimit.truncated``, ``is_success`` (tasks that define it), the ``episode_*``
        metrics and the reward terms (and ``episode_K`` with ``episode_k01=True``);
        ``info_keys="all"`` adds the full single-env info to every step (slower with many
        envs). ``seed()`` and ``set_options()`` act at the next
        ``reset()``, as SB3 prescribes; env ``i`` is seeded with ``seed + i``.
        """

        def __init__(self, num_envs: int = 1, max_episode_steps: int | None = 800,
                     render_mode: str | None = None, params: Any = None,
                     parallel: bool | None = None, info_keys: str = "final",
                     render_width: int = 256, render_height: int = 256, **kwargs: Any):
            if info_keys not in ("final", "all"):
                raise ValueError(f"info_keys must be 'final' or 'all', got {info_keys!r}")
            if render_mode not in (None, "rgb_array"):
                raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
            self._b = _Batch(num_envs, max_episode_steps, params=params, parallel=parallel,
                             **kwargs)
            self.render_mode = render_mode
            self.render_width = int(render_width)
            self.render_height = int(render_height)
            self.info_keys = info_keys
            self.max_episode_steps = self._b.max_episode_steps
            obs_space, act_space = self._b.settings.single_spaces()
            super().__init__(self._b.num_envs, obs_space, act_space)
            self._actions: np.ndarray | None = None
            #: optional ``f(i) -> options or None``: the reset options of env ``i`` at every
            #: reset and autoreset (start-state curricula); ``set_options`` wins where given
            self.reset_options_fn: Callable[[int], Mapping[str, Any] | None] | None = None

        def _start_options(self, idx: Sequence[int], given: Sequence[Any]) -> list[Any]:
            fn = self.reset_options_fn
            return [g or (fn(i) if fn is not None else None) for i, g in zip(idx, given)]

        @property
        def settings(self) -> EnvSettings:
            return self._b.settings

        @property
        def core(self) -> BalloonBatch:
            return self._b.core

        def reset(self) -> np.ndarray:
            b = self._b
            n = self.num_envs
            b.seed_envs(self._seeds)
            b.core.JOB[:] = K.SKIP
            b.stage_resets(range(n), self._start_options(range(n), [o or None for o in self._options]))
            b.run(list(range(n)))
            self.reset_infos = [b.core.reset_info(i) for i in range(n)]
            self._reset_seeds()
            self._reset_options()
            return b.core.OBS.copy()

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = self._b.check_actions(actions)

        def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
            b = self._b
            if self._actions is None:
                raise RuntimeError("step_async() must come before step_wait()")
            if not b.has_reset.all():
                raise RuntimeError("call reset() before step()")
            core = b.core
            core.A[:] = self._actions
            self._actions = None
            core.JOB[:] = K.STEP
            b.run(())
            stepped = np.ones(self.num_envs, dtype=bool)
            terminated, truncated = b.outcome(stepped)
            dones = terminated | truncated
            obs = core.OBS.copy()
            rewards = core.REW.astype(np.float32)
            if self.info_keys == "all":
                infos = [core.step_info(i) for i in range(self.num_envs)]
            else:
                infos = [{} for _ in range(self.num_envs)]
            done_idx = np.flatnonzero(dones).tolist()
            if done_idx:
                K01 = b.k01(done_idx) if b.episode_k01 else None
                for i in done_idx:
                    info = infos[i] if self.info_keys == "all" else core.step_info(i)
                    if K01 is not None:
                        info["episode_K"] = float(K01[i])
                    info["terminal_observation"] = obs[i].copy()
                    info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                    infos[i] = info
                core.JOB[:] = K.SKIP
                b.stage_resets(done_idx, self._start_options(done_idx, [None] * len(done_idx)))
                b.run(done_idx)
                obs[done_idx] = core.OBS[done_idx]
                for i in done_idx:
                    self.reset_infos[i] = core.reset_info(i)
            return obs, rewards, dones, infos

        def close(self) -> None:
            pass

        def get_images(self) -> Sequence[np.ndarray | None]:
            if self.render_mode != "rgb_array":
                return [None] * self.num_envs
            return list(self._b.frames(self.render_width, self.render_height))

        def _attr(self, name: str, i: int) -> Any:
            if name == "params":
                return BalloonParams(*self._b.core.PB[i].tolist())
            if name in ("render_mode", "settings", "max_episode_steps", "observation_space",
                        "action_space", "render_width", "render_height"):
                return getattr(self, name)
            raise AttributeError(f"the balloon envs have no attribute {name!r}")

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            return [self._attr(attr_name, i) for i in self._b.indices(indices)]

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            if attr_name == "params":
                self._b.set_params(value, self._b.indices(indices))
                return
            raise AttributeError(f"cannot set {attr_name!r} on the balloon envs; "
                                 f"use env_method('set_params', ...)")

        def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                       **method_kwargs: Any) -> list[Any]:
            idx = self._b.indices(indices)
            if method_name == "set_params":
                for i in idx:
                    self._b.set_params(*method_args, indices=[i], **method_kwargs)
                return [None] * len(idx)
            if method_name == "episode_metrics":
                return [self._b.core.episode_metrics(i) for i in idx]
            if method_name == "apex_history":
                return [self._b.core.apex_history(i) for i in idx]
            raise AttributeError(f"the balloon envs have no method {method_name!r}; available: "
                                 f"set_params, episode_metrics, apex_history")

        def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
            return [False] * len(self._b.indices(indices))

    SB3VecEnv.__module__ = __name__
    SB3VecEnv.__qualname__ = "SB3VecEnv"
    _SB3_CLASS = SB3VecEnv
    return SB3VecEnv


def make_sb3_vec_env(env_id: str = "LCEBalloonJump-v0", n_envs: int = 1, **kwargs: Any) -> Any:
    """An SB3 ``VecEnv`` of ``n_envs`` balloons configured as the registered ``env_id``.

    The registration's kwargs and ``max_episode_steps`` are used, updated by ``kwargs``.

    >>> venv = make_sb3_vec_env("LCEBalloonJump-v0", n_envs=4)  # doctest: +SKIP
    >>> from stable_baselines3 import PPO  # doctest: +SKIP
    >>> PPO("MlpPolicy", venv).learn(10_000)  # doctest: +SKIP
    """
    import gymnasium as gym

    spec = gym.spec(env_id)
    if not str(spec.entry_point).startswith("lce_jump_env."):
        raise ValueError(f"{env_id!r} is not a balloon env (entry point {spec.entry_point!r}); make_sb3_vec_env builds the LCEBalloonJump* ids only")
    kw = dict(spec.kwargs or {})
    kw.setdefault("max_episode_steps", spec.max_episode_steps)
    kw.update(kwargs)
    return _sb3_class()(num_envs=n_envs, **kw)


def __getattr__(name: str) -> Any:
    if name == "SB3VecEnv":
        return _sb3_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
