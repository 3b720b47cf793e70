"""Batched envs over one numba core: a Gymnasium ``VectorEnv`` and a Stable-Baselines3 ``VecEnv``.

Both step every env of the batch in one call of :func:`lce_jump_env.physics.batch_run`
(``prange`` over the cores), resets included, and both give the same trajectories as the single
:class:`~lce_jump_env.envs.env.LCEBalloonJumpEnv` seeded with ``seed + i``.

- :class:`LCEBalloonJumpVectorEnv`: ``gymnasium.make_vec("LCEBalloonJump-v0", num_envs=N,
  vectorization_mode="vector_entry_point")``. Autoreset ``NEXT_STEP`` by default (Gymnasium's
  convention: the step after an episode ends resets that env, ignores its action and returns
  reward 0); ``SAME_STEP`` (``info["final_obs"]``, ``info["final_info"]``) and ``DISABLED``
  (``reset(options={"reset_mask": mask})``) on request. ``info`` is a dict of arrays with
  ``_key`` masks, as ``SyncVectorEnv`` builds it.
- ``SB3VecEnv`` (or :func:`make_sb3_vec_env`): a ``stable_baselines3`` ``VecEnv``; it resets
  an env in the step its episode ends and puts ``terminal_observation`` and
  ``TimeLimit.truncated`` into that env's info. The class lives in :mod:`lce_jump_env.envs.sb3`,
  which (with Stable-Baselines3) is imported only when this class is first used.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .. import physics as K
from .batch import VecBatch
from .core import EnvSettings
from .orbit import agent_observation, apply_dense
from ..params import BalloonParams, as_options
from ..plant import BalloonBatch

__all__ = ["LCEBalloonJumpVectorEnv", "make_sb3_vec_env", "SB3VecEnv"]


def _post(core: BalloonBatch, steps: np.ndarray, max_steps: int | None, stepped: np.ndarray,
          reset: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None,
                                      dict[str, Any]]:
    """The bookkeeping after a batch call, in one kernel call (:func:`physics.vector_post`):
    counts the steps of the ``stepped`` envs and returns ``(rewards, terminated, truncated,
    done, info)``, ``done`` None when no env is done.

    ``info`` is the Gymnasium vector info: the single envs' info keys as arrays with ``_key``
    masks, as ``SyncVectorEnv`` builds it. Entries an env does not have are 0 (None for
    strings) and masked out; keys no env has are left out. Every array is new (rows of fresh
    blocks).
    """
    n = core.n
    FB = np.empty((K.N_VP_F, n))
    IB = np.empty((K.N_VP_I, n), dtype=np.int64)
    BB = np.empty((K.N_VP_B, n), dtype=bool)
    n_some, n_st, n_had, n_err, n_fail, n_done = K.vector_post(
        core.blocks[0], core.blocks[1], steps, -1 if max_steps is None else max_steps, stepped,
        reset, FB, IB, BB)
    (rew, t, intensity, rp, term0, term1, term2, apex, err, mean_h) = FB
    napex, nep, period = IB
    (terminated, truncated, done, contact, lit, success, failed, m_t, m_contact, m_lit,
     m_intensity, m_rp, m_napex, m_term0, m_term1, m_term2, m_apex, m_err, m_success, m_mean_h,
     m_nep, m_period, m_failed) = BB
    names = core.term_names
    if n_st == n and n_some == n and not (n_had or n_err or n_fail):
        # the common case, every env stepped, no apex: the whole dict at once
        if core.has_success:
            return rew, terminated, truncated, done if n_done else None, {
                "t": t, "_t": m_t, "in_contact": contact, "_in_contact": m_contact, "lit": lit,
                "_lit": m_lit, "intensity": intensity, "_intensity": m_intensity,
                "painting_radius": rp, "_painting_radius": m_rp, "n_apexes": napex,
                "_n_apexes": m_napex, names[0]: term0, "_" + names[0]: m_term0,
                names[1]: term1, "_" + names[1]: m_term1, names[2]: term2,
                "_" + names[2]: m_term2, "is_success": success, "_is_success": m_success,
                "episode_mean_apex_height": mean_h, "_episode_mean_apex_height": m_mean_h,
                "episode_n_apexes": nep, "_episode_n_apexes": m_nep, "episode_period": period,
                "_episode_period": m_period}
    info: dict[str, Any] = {}
    if n_some:
        info.update(t=t, _t=m_t, in_contact=contact, _in_contact=m_contact, lit=lit,
                    _lit=m_lit, intensity=intensity, _intensity=m_intensity,
                    painting_radius=rp, _painting_radius=m_rp)
    if n_st:
        info["n_apexes"] = napex
        info["_n_apexes"] = m_napex
        info[names[0]] = term0
        info["_" + names[0]] = m_term0
        info[names[1]] = term1
        info["_" + names[1]] = m_term1
        info[names[2]] = term2
        info["_" + names[2]] = m_term2
        if n_had:
            info["apex_height"] = apex
            info["_apex_height"] = m_apex
        if n_err:
            info["return_error"] = err
            info["_return_error"] = m_err
        if core.has_success:
            info["is_success"] = success
            info["_is_success"] = m_success
        info.update(episode_mean_apex_height=mean_h, _episode_mean_apex_height=m_mean_h,
                    episode_n_apexes=nep, _episode_n_apexes=m_nep, episode_period=period,
                    _episode_period=m_period)
        if n_fail:
            info["sim_failed"] = failed
            info["_sim_failed"] = m_failed
            status = np.full(n, None, dtype=object)
            for i in np.flatnonzero(failed):
                status[i] = K.STATUS_NAMES[int(core.DIAG[i, K.D_STATUS])]
            info["sim_status"] = status
            info["_sim_status"] = failed.copy()
    return rew, terminated, truncated, done if n_done else None, info


def _info_arrays(core: BalloonBatch, stepped: np.ndarray, reset: np.ndarray,
                 failed: np.ndarray) -> dict[str, Any]:
    """The info arrays of a reset (``stepped`` all False): see :func:`_post`."""
    assert not stepped.any() and not failed.any()
    return _post(core, np.zeros(core.n, dtype=np.int64), None, stepped, reset)[4]


def _with_draws(info: dict[str, Any], b: VecBatch, reset: np.ndarray) -> dict[str, Any]:
    """``info`` with ``plant_draws`` (the plants drawn until one beats, ``param_jitter``) for
    the envs just reset."""
    if b.settings.plant.param_jitter > 0 and reset.any():
        info["plant_draws"] = np.where(reset, b.draws, 0)
        info["_plant_draws"] = reset.copy()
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

    Takes every keyword of :class:`~lce_jump_env.envs.env.LCEBalloonJumpEnv`, plus:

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
        self._b = VecBatch(num_envs, max_episode_steps, params=params, parallel=parallel, **kwargs)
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
        self._any_done = False
        # constant masks (never written): no env, every env
        self._none = np.zeros(self.num_envs, dtype=bool)
        self._all = np.ones(self.num_envs, dtype=bool)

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
        self._prev_done = self._prev_done & ~mask
        self._any_done = bool(self._prev_done.any())
        info = _with_draws(_info_arrays(b.core, self._none, mask, self._none), b, mask)
        return agent_observation(b.settings, b.core.OBS), info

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
        if not b.all_reset:
            raise RuntimeError("call reset() before step()")
        core = b.core
        b.set_actions(actions)
        mode = self.autoreset_mode
        if mode is AutoresetMode.NEXT_STEP and self._any_done:
            reset = self._prev_done
            stepped = ~reset
            idx = np.flatnonzero(reset).tolist()
            core.JOB[:] = K.STEP
            b.stage_resets(idx, [None] * len(idx))
            b.run(idx)
        else:
            if mode is AutoresetMode.DISABLED and self._any_done:
                raise RuntimeError(f"envs {np.flatnonzero(self._prev_done).tolist()} have ended; "
                                   f"reset them with options={{'reset_mask': mask}} first")
            reset = self._none
            stepped = self._all
            core.JOB[:] = K.STEP
            core.run()
        apply_dense(b.settings, core, stepped)
        obs = agent_observation(b.settings, core.OBS)
        rewards, terminated, truncated, done, info = _post(core, b.steps, b.max_episode_steps,
                                                           stepped, reset)
        _with_draws(info, b, reset)
        any_done = done is not None
        if not any_done:
            done = self._none
        if b.episode_k01 and any_done:
            info["episode_K"] = b.k01(np.flatnonzero(done))
            info["_episode_K"] = done.copy()
        if mode is AutoresetMode.SAME_STEP and any_done:
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = obs[i].copy()
            di = np.flatnonzero(done).tolist()
            core.JOB[:] = K.SKIP
            b.stage_resets(di, [None] * len(di))
            b.run(di)
            obs[done] = agent_observation(b.settings, core.OBS[done])
            reset_info = _with_draws(_info_arrays(core, self._none, done, self._none), b, done)
            final_info = {k: _masked(v, info["_" + k] & done)
                          for k, v in info.items() if not k.startswith("_")}
            final_info.update({"_" + k: info["_" + k] & done for k in list(final_info)})
            info = _merge_infos(info, reset_info, done)
            info["final_obs"] = final_obs
            info["_final_obs"] = done.copy()
            info["final_info"] = final_info
            info["_final_info"] = done.copy()
        self._prev_done = done
        self._any_done = any_done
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
def _sb3_class() -> type:
    """The SB3 ``VecEnv`` class (:class:`lce_jump_env.envs.sb3.SB3VecEnv`), imported on first use
    (SB3 is an optional dependency)."""
    from .sb3 import SB3VecEnv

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

