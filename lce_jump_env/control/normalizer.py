"""``VecNormalize`` statistics in a data-only file (``vecnormalize.npz``).

SB3's ``VecNormalize.save``/``load`` pickle the whole wrapper, and unpickling a file runs
whatever code the file names: a crafted ``vecnormalize.pkl`` in a folder from someone else
executes a command the moment it is loaded. The npz written here holds only numbers, and
:func:`load_vecnormalize` reads it with ``allow_pickle=False``:

=============  =====================================================
``obs_mean``   running mean of the observations (shape of one obs)
``obs_var``    running variance of the observations (same shape)
``obs_count``  number of observations behind the two (scalar)
``ret_mean``   running mean of the discounted returns (scalar)
``ret_var``    running variance of the discounted returns (scalar)
``ret_count``  number of returns behind the two (scalar)
``clip_obs``, ``clip_reward``, ``epsilon``, ``gamma``   the wrapper's settings (scalars)
``norm_obs``, ``norm_reward``                           its switches (bool scalars)
=============  =====================================================

A ``vecnormalize.pkl`` (older runs) is read only by :func:`load_vecnormalize_pickle`, which
callers reach only behind an explicit ``--trust-pickle``.
"""

from __future__ import annotations

from pathlib import Path
from typing import IO, Any

import numpy as np

from .folder import ModelFolderError

__all__ = ["NPZ_NAME", "PKL_NAME", "NPZ_KEYS", "NormalizerError", "save_vecnormalize",
           "read_stats", "load_vecnormalize", "load_vecnormalize_pickle"]

NPZ_NAME = "vecnormalize.npz"
PKL_NAME = "vecnormalize.pkl"
#: the arrays of a ``vecnormalize.npz``, exactly
NPZ_KEYS = ("obs_mean", "obs_var", "obs_count", "ret_mean", "ret_var", "ret_count", "clip_obs",
            "clip_reward", "epsilon", "gamma", "norm_obs", "norm_reward")


class NormalizerError(ModelFolderError):
    """A normaliser file that cannot be used (the message says why and what to do)."""


def save_vecnormalize(vn: Any, path: str | Path | IO[bytes]) -> Path | IO[bytes]:
    """Write the statistics and settings of the ``VecNormalize`` ``vn`` to the npz ``path`` (or
    to an open binary file, e.g. :func:`agents.lib.provenance.atomic_write`'s)."""
    if not hasattr(path, "write"):
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
    obs_rms = getattr(vn, "obs_rms", None)  # SB3 makes none with norm_obs=False
    if isinstance(obs_rms, dict):
        raise NormalizerError("dict observation spaces are not supported by vecnormalize.npz")
    shape = vn.observation_space.shape
    np.savez(path,
             obs_mean=np.zeros(shape) if obs_rms is None else np.asarray(obs_rms.mean, np.float64),
             obs_var=np.ones(shape) if obs_rms is None else np.asarray(obs_rms.var, np.float64),
             obs_count=np.float64(0.0 if obs_rms is None else obs_rms.count),
             ret_mean=np.float64(vn.ret_rms.mean), ret_var=np.float64(vn.ret_rms.var),
             ret_count=np.float64(vn.ret_rms.count),
             clip_obs=np.float64(vn.clip_obs), clip_reward=np.float64(vn.clip_reward),
             epsilon=np.float64(vn.epsilon), gamma=np.float64(vn.gamma),
             norm_obs=np.bool_(vn.norm_obs), norm_reward=np.bool_(vn.norm_reward))
    return path


def read_stats(path: str | Path, obs_shape: tuple[int, ...] | None = None) -> dict[str, np.ndarray]:
    """The arrays of the npz ``path``, checked: exactly :data:`NPZ_KEYS`, numeric, finite, the
    scalars scalar, the variances and counts non-negative and (when given) ``obs_mean`` and
    ``obs_var`` of shape ``obs_shape``."""
    from .folder import MAX_STATS_BYTES, ModelFolderError, read_npz

    path = Path(path)
    try:
        d = read_npz(path, str(path), MAX_STATS_BYTES)
    except ModelFolderError as e:
        raise NormalizerError(f"{e} (not a readable vecnormalize.npz)") from None
    if set(d) != set(NPZ_KEYS):
        raise NormalizerError(f"{path}: expected the arrays {list(NPZ_KEYS)}, found {sorted(d)}")
    for k, v in d.items():
        if v.dtype.kind not in "fiub":
            raise NormalizerError(f"{path}: {k} has dtype {v.dtype}, expected numbers")
        if not np.all(np.isfinite(v.astype(np.float64))):
            raise NormalizerError(f"{path}: {k} is not finite")
        if k not in ("obs_mean", "obs_var") and v.shape != ():
            raise NormalizerError(f"{path}: {k} must be a scalar, has shape {v.shape}")
    if d["obs_mean"].shape != d["obs_var"].shape:
        raise NormalizerError(f"{path}: obs_mean {d['obs_mean'].shape} and obs_var "
                              f"{d['obs_var'].shape} differ in shape")
    if obs_shape is not None and d["obs_mean"].shape != tuple(obs_shape):
        raise NormalizerError(f"{path}: statistics of observations of shape {d['obs_mean'].shape}, "
                              f"but the env's observations have shape {tuple(obs_shape)}")
    if np.any(d["obs_var"] < 0) or d["ret_var"] < 0 or d["obs_count"] < 0 or d["ret_count"] < 0:
        raise NormalizerError(f"{path}: negative variance or count")
    # the transform is clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs): a clip
    # <= 0 maps every observation to one value, and epsilon = 0 with a zero variance divides
    # by zero
    for k in ("clip_obs", "clip_reward", "epsilon"):
        if not d[k] > 0:
            raise NormalizerError(f"{path}: {k} must be > 0, got {float(d[k])!r}: the file is "
                                  f"damaged or edited")
    if not 0 < d["gamma"] <= 1:
        raise NormalizerError(f"{path}: gamma must lie in (0, 1], got {float(d['gamma'])!r}")
    return d


def load_vecnormalize(path: str | Path, venv: Any, training: bool = True) -> Any:
    """A ``VecNormalize`` around ``venv`` with the statistics and settings of the npz ``path``."""
    from stable_baselines3.common.vec_env import VecNormalize

    d = read_stats(path, venv.observation_space.shape)
    vn = VecNormalize(venv, training=training, norm_obs=bool(d["norm_obs"]),
                      norm_reward=bool(d["norm_reward"]), clip_obs=float(d["clip_obs"]),
                      clip_reward=float(d["clip_reward"]), gamma=float(d["gamma"]),
                      epsilon=float(d["epsilon"]))
    if hasattr(vn, "obs_rms"):  # SB3 makes none with norm_obs=False
        vn.obs_rms.mean = d["obs_mean"].astype(np.float64)
        vn.obs_rms.var = d["obs_var"].astype(np.float64)
        vn.obs_rms.count = float(d["obs_count"])
    vn.ret_rms.mean = np.float64(d["ret_mean"])
    vn.ret_rms.var = np.float64(d["ret_var"])
    vn.ret_rms.count = float(d["ret_count"])
    return vn


def load_vecnormalize_pickle(path: str | Path, venv: Any) -> Any:
    """``VecNormalize.load(path, venv)``: unpickles ``path``, which runs any code it names.

    Call only for a file you made yourself (the scripts reach this behind ``--trust-pickle``).
    """
    from stable_baselines3.common.vec_env import VecNormalize

    return VecNormalize.load(str(path), venv)
