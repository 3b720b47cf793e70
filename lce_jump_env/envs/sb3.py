"""The Stable-Baselines3 ``VecEnv`` of the balloon envs on the batched numba core.

Imported on first use (:func:`lce_jump_env.envs.vector.make_sb3_vec_env`,
``lce_jump_env.envs.vector.SB3VecEnv``): Stable-Baselines3 is an optional dependency.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .. import physics as K
from .batch import VecBatch
from .core import EnvSettings
from .orbit import agent_observation, apply_dense
from ..params import BalloonParams
from ..plant import BalloonBatch

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as e:  # pragma: no cover - depends on the installation
    raise ImportError("the SB3 adapter needs stable-baselines3: pip install "
                      "'lce_jump_env[train]'") from e

__all__ = ["SB3VecEnv"]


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
        self._b = VecBatch(num_envs, max_episode_steps, params=params, parallel=parallel,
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
        self.reset_infos = [self._reset_info(i) for i in range(n)]
        self._reset_seeds()
        self._reset_options()
        return agent_observation(b.settings, b.core.OBS)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self._b.check_actions(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        b = self._b
        if self._actions is None:
            raise RuntimeError("step_async() must come before step_wait()")
        if not b.all_reset:
            raise RuntimeError("call reset() before step()")
        core = b.core
        core.A[:] = self._actions
        self._actions = None
        core.JOB[:] = K.STEP
        b.run(())
        apply_dense(b.settings, core)
        stepped = np.ones(self.num_envs, dtype=bool)
        terminated, truncated = b.outcome(stepped)
        dones = terminated | truncated
        obs = agent_observation(b.settings, core.OBS)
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
            obs[done_idx] = agent_observation(b.settings, core.OBS[done_idx])
            for i in done_idx:
                self.reset_infos[i] = self._reset_info(i)
        return obs, rewards, dones, infos

    def _reset_info(self, i: int) -> dict[str, Any]:
        info = self._b.core.reset_info(i)
        if self._b.settings.plant.param_jitter > 0:
            info["plant_draws"] = int(self._b.draws[i])
        return info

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
