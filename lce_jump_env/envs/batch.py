"""What the vector front ends share (:class:`~lce_jump_env.envs.vector.LCEBalloonJumpVectorEnv` and
the SB3 adapter :class:`~lce_jump_env.envs.sb3.SB3VecEnv`): the plant, per-env generators and nominal
parameters, episode steps, staged resets and checked actions."""

from __future__ import annotations

import math
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from gymnasium.utils import seeding

from .. import physics as K
from .core import EnvSettings
from ..params import BalloonParams, as_real_array
from ..plant import BalloonBatch

__all__ = ["VecBatch"]


class VecBatch:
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
            self.nominal = [self.settings.plant.params] * n
        self.core = BalloonBatch(n, self.settings.plant_config, parallel)
        for i, p in enumerate(self.nominal):
            self.core.PB[i] = self.core.P[i] = p.as_array()
        self.episode_k01 = bool(episode_k01)
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.steps = np.zeros(n, dtype=np.int64)
        #: the plants drawn at each env's last reset (``param_jitter``: until one beats)
        self.draws = np.ones(n, dtype=np.int64)
        self.has_reset = np.zeros(n, dtype=bool)
        #: whether every env has been reset once (``has_reset.all()``)
        self.all_reset = False

    def _as_nominal(self, p: Any) -> BalloonParams:
        if isinstance(p, BalloonParams):
            return p
        if isinstance(p, Mapping) or p is None:
            return self.settings.plant.params.replace(**dict(p or {}))
        raise TypeError(f"a parameter set must be a BalloonParams or a mapping, got {p!r}")

    def _check_nominal(self, p: BalloonParams) -> BalloonParams:
        if self.settings.orbit is not None and p != self.settings.plant.params:
            raise ValueError("obs_mode='orbit' and the dense reward use the orbit of the nominal "
                             "plant: per-env parameters cannot differ from it")
        return self.settings.actuator.check_nominal(p)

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
            ep = self.settings.draw_episode(self.rngs[i], opt, self.nominal[i])
            core.set_start(i, ep.state, ep.params, ep.warmup, ep.sensor_rng, ep.drift)
            self.draws[i] = ep.draws
            core.JOB[i] = K.RESET
            self.steps[i] = 0
            self.has_reset[i] = True
        self.all_reset = bool(self.has_reset.all())

    def set_actions(self, actions: Any) -> None:
        """Check ``actions`` (:meth:`check_actions`) and put them into the core's ``A``."""
        A = self.core.A
        if (type(actions) is np.ndarray and actions.shape == A.shape
                and actions.dtype.char in "fd" and not self.settings.actuator.action_levels):
            # the common case in one kernel call: copy (to float64) and check finiteness
            if K.copy_actions(actions, A):
                return
        A[:] = self.check_actions(actions)

    @property
    def action_shape(self) -> tuple[int, ...]:
        """The declared shape of a batch of actions: ``(num_envs, act_dim)``, or ``(num_envs,)``
        for a ``Discrete`` action (``action_levels`` with one control)."""
        act = self.settings.actuator
        if act.action_levels and act.act_dim == 1:
            return (self.num_envs,)
        return (self.num_envs, act.act_dim)

    def check_actions(self, actions: Any) -> np.ndarray:
        """The checked actions as the core's ``(num_envs, act_dim)`` rows: of the declared
        shape (:attr:`action_shape`, nothing else is reshaped), finite, not booleans."""
        a = as_real_array(actions, "actions", allow_bool=False)
        shape = self.action_shape
        if a.shape != shape:
            raise ValueError(f"actions must have shape {shape} ({self.num_envs} envs x "
                             f"{self.settings.actuator.act_dim} controls{', one level each' if len(shape) == 1 else ''}), "
                             f"got {a.shape}; build them with the env's action_space")
        a = a.reshape(self.num_envs, self.settings.actuator.act_dim)
        if not np.isfinite(a).all():
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1)).tolist()
            raise ValueError(f"actions must be finite; envs {bad} got NaN or inf")
        return self.settings.actuator.action_values(a, "actions")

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
