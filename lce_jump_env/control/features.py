"""Observation features for stabilising one orbit: the deviation from its section state, magnified.

An unstable period-1 orbit is held by feedback on deviations of a few thousandths (the action
band can correct at most about 0.005 along the unstable direction of the h = 2.505 orbit).
In the env's observation, normalised for the whole chaotic attractor, such deviations are
1e-3 of an observation unit, so a policy network would need weights in the hundreds before it
could feed them back, far beyond what PPO's small steps reach. ``OrbitFeatures`` appends
``clip((x - x*) / scale)`` for ``x = (y, ydot, r, phi)``, the deviation of the state at the
maximum of ``r`` from the orbit's fixed point of the section map, so that the feedback needs
weights of order one (what OGY's linearisation does by hand). The beating coordinates matter:
the section map of the orbit has eigenvalues -2.34 (unstable), -0.36, 0.78 (the beating, slow)
and 0.01, and a feedback on ``(y, ydot)`` alone holds nothing. It is meant for the
one-decision-per-cycle variant, whose observations are taken at the maxima of ``r``.

In a training config (RL Zoo layout)::

    vec_env_wrapper:
      - agents.features.OrbitFeaturesVecEnv: {scale: 0.005}

``agents.train`` wraps the training and evaluation envs; ``lce_jump_env.load_policy`` (the benchmark,
``agents.evaluate``) applies the same transform from the run's ``config.yaml``. The wrapper's
``w_lqr`` (default 0) adds ``w_lqr * exp(-q / rho)``, the dense reward :mod:`agents.fvi` trains on
(``q`` the section LQR's cost-to-go of the deviation), and
``w_distance`` (default 0) adds ``w_distance * exp(-|z| / 2)`` to the training reward, ``z``
the scaled deviation: a shaping toward the orbit's section state, not part of the task.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lce_jump_env.envs.tasks import ORBIT_2505
from lce_jump_env.plant import OBS_CENTER, OBS_SCALE, SECTION_IDX

__all__ = ["OrbitFeatures", "OrbitFeaturesVecEnv", "WRAPPERS", "wrapper_transform"]

#: the h = 2.505 period-1 orbit at I = 0.51 (one jump per beat): (y, ydot, r, phi) at the
#: maximum of r, the fixed point of the env's section map at a = 0 (Newton on exact copies of
#: the env's core, finite-difference Jacobian; residual 4e-14)
ORBIT_STATE = tuple(ORBIT_2505[:3] + ORBIT_2505[4:])
# SECTION_IDX: y, ydot, r, phi in the observation as in the state (rdot = 0 at the section)


class OrbitFeatures:
    """``obs -> [obs, clip((x - x*) / scale, -clip, clip)]`` with ``x = (y, ydot, r, phi)``."""

    n_extra = 4

    def __init__(self, center: tuple[float, ...] | list[float] = ORBIT_STATE, scale: float = 0.005,
                 clip: float = 10.0, lqr_feature: bool = False):
        c = np.asarray(center, dtype=float)
        if c.shape != (4,) or not np.all(np.isfinite(c)):
            raise ValueError(f"OrbitFeatures: center must be 4 finite numbers (y, ydot, r, phi), "
                             f"got {center!r}")
        for name, v in (("scale", scale), ("clip", clip)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
                raise ValueError(f"OrbitFeatures: {name} must be a positive number, got {v!r}")
        self.center, self.scale, self.clip = c, float(scale), float(clip)
        if not isinstance(lqr_feature, bool):
            raise ValueError(f"OrbitFeatures: lqr_feature must be true or false, got {lqr_feature!r}")
        self.K = None
        if lqr_feature:  # the section LQR's action -K (x - x*) as one more feature
            from .section import section_model

            self.K = section_model("LCEBalloonJumpCycle-v0").K
        self.n_extra = 5 if lqr_feature else 4

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        x = obs[..., SECTION_IDX] * OBS_SCALE[SECTION_IDX] + OBS_CENTER[SECTION_IDX]
        f = np.clip((x - self.center) / self.scale, -self.clip, self.clip)
        if self.K is not None:
            u = np.clip(-(x - self.center) @ self.K, -self.clip, self.clip)[..., None]
            f = np.concatenate([f, u], axis=-1)
        return np.concatenate([obs, f.astype(np.float32)], axis=-1)


def _vec_wrapper_class() -> type:
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class OrbitFeaturesVecEnv(VecEnvWrapper):
        """SB3 ``VecEnvWrapper`` applying :class:`OrbitFeatures` (also to
        ``terminal_observation``)."""

        def __init__(self, venv: Any, w_distance: float = 0.0, w_lqr: float = 0.0, **kw: Any):
            self.transform = OrbitFeatures(**kw)
            for name, v in (("w_distance", w_distance), ("w_lqr", w_lqr)):
                if not (np.isfinite(v) and v >= 0):
                    raise ValueError(f"OrbitFeaturesVecEnv: {name} must be >= 0, got {v!r}")
            self.w_distance, self.w_lqr = float(w_distance), float(w_lqr)
            self.lqr = None
            if self.w_lqr:  # the section LQR's cost-to-go of the h = 2.505 orbit (agents.fvi)
                from .lookahead import lqr_cost

                self.lqr = lqr_cost("LCEBalloonJumpCycle-v0")
            lo, hi = venv.observation_space.low, venv.observation_space.high
            c = self.transform.clip
            k = self.transform.n_extra
            space = spaces.Box(np.r_[lo, [-c] * k].astype(np.float32),
                               np.r_[hi, [c] * k].astype(np.float32), dtype=np.float32)
            super().__init__(venv, observation_space=space)

        def reset(self) -> np.ndarray:
            return self.transform(self.venv.reset())

        def step_wait(self):
            obs, rew, done, infos = self.venv.step_wait()
            for info in infos:
                if "terminal_observation" in info:
                    info["terminal_observation"] = self.transform(info["terminal_observation"])
            out = self.transform(obs)
            if self.w_distance:  # training-time shaping: closeness to the orbit's section state
                z = out[:, -self.transform.n_extra:]
                rew = rew + np.float32(self.w_distance) * np.exp(-np.linalg.norm(z, axis=1) / 2.0
                                                                 ).astype(np.float32)
            if self.w_lqr:  # training-time dense reward: exp(-q / rho) of the section state
                x = obs[:, SECTION_IDX].astype(np.float64) * OBS_SCALE[SECTION_IDX] \
                    + OBS_CENTER[SECTION_IDX]
                d = x - np.asarray(self.lqr["x_star"])
                q = np.einsum("ni,ij,nj->n", d, np.asarray(self.lqr["P"]), d) / self.lqr["rho"]
                rew = rew + np.float32(self.w_lqr) * np.exp(-q).astype(np.float32)
            return out, rew, done, infos

    return OrbitFeaturesVecEnv


def __getattr__(name: str) -> Any:  # the SB3 class is built on first use (optional dependency)
    if name == "OrbitFeaturesVecEnv":
        return _vec_wrapper_class()
    raise AttributeError(name)


#: wrapper kwargs that shape the training reward only (not part of the observation transform)
TRAINING_ONLY = ("w_distance", "w_lqr")
#: the wrappers a config's ``vec_env_wrapper`` may name -> (transform class)
#: (the names are those of the configs, ``agents.features.*`` as before the move to agents.lib)
WRAPPERS = {"agents.features.OrbitFeaturesVecEnv": OrbitFeatures}
#: the same names -> a function returning the SB3 ``VecEnvWrapper`` class
VEC_WRAPPERS = {"agents.features.OrbitFeaturesVecEnv": _vec_wrapper_class}


def wrapper_transform(spec: list[Any] | None):
    """The composed observation transform of a config's ``vec_env_wrapper`` list (or None)."""
    if not spec:
        return None
    fns = []
    for name, kw in parse_wrappers(spec):
        fns.append(WRAPPERS[name](**{k: v for k, v in kw.items() if k not in TRAINING_ONLY}))

    def apply(obs: np.ndarray) -> np.ndarray:
        for f in fns:
            obs = f(obs)
        return obs

    return apply


def parse_wrappers(spec: Any) -> list[tuple[str, dict[str, Any]]]:
    """``[(name, kwargs), ...]`` from the RL Zoo list form; a clear error for anything else."""
    if isinstance(spec, (str, dict)):
        spec = [spec]
    if not isinstance(spec, list):
        raise ValueError(f"vec_env_wrapper must be a list of wrapper names or {{name: kwargs}}, "
                         f"got {spec!r}")
    out = []
    for item in spec:
        if isinstance(item, str):
            name, kw = item, {}
        elif isinstance(item, dict) and len(item) == 1:
            (name, kw), = item.items()
            kw = dict(kw or {})
        else:
            raise ValueError(f"vec_env_wrapper entry {item!r}: expected a name or {{name: kwargs}}")
        if name not in WRAPPERS:
            raise ValueError(f"vec_env_wrapper {name!r} is not known; available: {sorted(WRAPPERS)}")
        WRAPPERS[name](**{k: v for k, v in kw.items() if k not in TRAINING_ONLY})  # validate now
        out.append((name, kw))
    return out


def wrap_vec_env(venv: Any, spec: Any) -> Any:
    """``venv`` wrapped by each wrapper of ``spec`` in order."""
    for name, kw in parse_wrappers(spec or []):
        venv = VEC_WRAPPERS[name]()(venv, **kw)
    return venv
