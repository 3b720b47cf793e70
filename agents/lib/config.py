"""Typed training configs read from RL Zoo style YAML files.

A file holds one block per env id::

    LCEBalloonJump-v0:
      n_envs: 16
      n_timesteps: 300000
      policy: MlpPolicy
      normalize: {norm_obs: true, norm_reward: true}
      policy_kwargs: {net_arch: [64, 64]}
      env_kwargs: {}
      # every other key is a keyword of the algorithm's constructor
      n_steps: 256
      learning_rate: lin_3e-4

which is also what ``python -m rl_zoo3.train --conf-file`` reads. :func:`load_config` turns a
block into a :class:`TrainConfig`; unknown keys, missing blocks and non-numbers where numbers are
expected are errors that name the problem. PyYAML (YAML 1.1, what RL Zoo reads with) takes
``3.0e5`` and ``3e-4`` (a float needs a dot and a signed exponent) for strings: they are read as
numbers here, with a :class:`ConfigWarning` that names them and says what to write (``300000``,
``3.0e+5``), since RL Zoo fails on them. ``lin_<x>`` is the RL Zoo's linear schedule from ``x``
to 0.
"""

from __future__ import annotations

import inspect
import math
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import yaml

from lce_jump_env.control.folder import ConfigError, read_yaml

__all__ = ["ALGOS", "ConfigError", "ConfigWarning", "TrainConfig", "load_config", "algo_class", "linear_schedule",
           "read_yaml", "dump_yaml"]

ALGOS = ("ppo", "sac")
#: keys of an RL Zoo block that are not algorithm keywords
ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "policy_kwargs", "env_kwargs",
            "vec_env_wrapper")
POLICY_KWARGS = ("net_arch", "activation_fn", "log_std_init", "ortho_init", "use_sde",
                 "squash_output", "share_features_extractor", "n_critics", "full_std",
                 "use_expln", "clip_mean", "optimizer_kwargs", "normalize_images")
NORMALIZE_KWARGS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
# keywords the scripts set themselves
#: algorithm keywords that may be strings (SAC's "auto" entropy coefficient, ...)
STRING_KWARGS = ("ent_coef", "target_entropy", "device")
#: whole-number algorithm keywords and their least value (``gradient_steps`` also takes -1)
COUNT_KWARGS = {"n_steps": 1, "batch_size": 1, "n_epochs": 1, "buffer_size": 1,
                "learning_starts": 0, "train_freq": 1, "gradient_steps": 1,
                "target_update_interval": 1}
#: algorithm keywords that are fractions in (0, 1]
UNIT_KWARGS = ("gamma", "gae_lambda", "tau")
RESERVED = ("env", "policy", "tensorboard_log", "seed", "device", "verbose", "_init_setup_model")


class ConfigWarning(UserWarning):
    """A config that this loader reads, but RL Zoo (or another YAML 1.1 reader) would not."""


def yaml11_strings(v: Any, where: str = "") -> list[str]:
    """``"key: 'value'"`` for every string in the YAML data ``v`` that is a number to Python but
    a string to YAML 1.1 (``3.0e5``, ``1e-3``, a quoted ``"64"``)."""
    if isinstance(v, Mapping):
        return [s for k, x in v.items() for s in yaml11_strings(x, f"{where}.{k}" if where else str(k))]
    if isinstance(v, list):
        return [s for i, x in enumerate(v) for s in yaml11_strings(x, f"{where}[{i}]")]
    if isinstance(v, str):
        try:
            float(v)
        except ValueError:
            return []
        return [f"{where}: {v!r}"]
    return []




class _NoAliasDumper(yaml.SafeDumper):
    """``yaml.SafeDumper`` that writes repeated objects out instead of as anchors and aliases
    (so every file the scripts write reads back through :func:`read_yaml`)."""

    def ignore_aliases(self, data):  # noqa: D102 (PyYAML hook)
        return True


def dump_yaml(data: Any, **kwargs: Any) -> str:
    """``yaml.safe_dump`` without anchors and aliases (what :func:`read_yaml` reads back)."""
    return yaml.dump(data, Dumper=_NoAliasDumper, **kwargs)


def algo_class(algo: str) -> type:
    """The Stable-Baselines3 class of ``algo`` (``"ppo"`` or ``"sac"``)."""
    if algo not in ALGOS:
        raise ConfigError(f"unknown algo {algo!r}; expected one of {list(ALGOS)}")
    import stable_baselines3 as sb3

    return getattr(sb3, algo.upper())


def linear_schedule(initial: float) -> Callable[[float], float]:
    """``progress_remaining * initial``: the RL Zoo's ``lin_<initial>`` schedule."""

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def _number(where: str, v: Any, integer: bool = False) -> float | int:
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            raise ConfigError(f"{where}: expected a number, got {v!r}") from None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {v!r}")
    if not math.isfinite(v):
        raise ConfigError(f"{where}: must be finite, got {v!r}")
    if integer:
        if v != int(v):
            raise ConfigError(f"{where}: expected a whole number, got {v!r}")
        return int(v)
    return v


def _coerce(where: str, v: Any) -> Any:
    """Numeric strings to numbers, recursively; other values unchanged."""
    if isinstance(v, str):
        try:
            x = float(v)
        except ValueError:
            return v
        return int(x) if x == int(x) and "." not in v and "e" not in v.lower() else x
    if isinstance(v, list):
        return [_coerce(where, x) for x in v]
    if isinstance(v, dict):
        return {k: _coerce(f"{where}.{k}", x) for k, x in v.items()}
    return v


@dataclass
class TrainConfig:
    """One resolved training config (an RL Zoo block plus the algorithm and env id).

    ``algo_kwargs`` holds every algorithm keyword (validated against the constructor of the SB3
    class); ``normalize`` is ``None`` (no ``VecNormalize``) or the ``VecNormalize`` keywords.
    """

    algo: str
    env_id: str
    n_envs: int = 1
    n_timesteps: int = 100_000
    policy: str = "MlpPolicy"
    normalize: dict[str, Any] | None = None
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    vec_env_wrapper: list[Any] | None = None
    algo_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        cls = algo_class(self.algo)
        w = f"{self.env_id} ({self.algo})"
        self.n_envs = _number(f"{w}: n_envs", self.n_envs, integer=True)
        self.n_timesteps = _number(f"{w}: n_timesteps", self.n_timesteps, integer=True)
        if self.n_envs < 1 or self.n_timesteps < 1:
            raise ConfigError(f"{w}: n_envs and n_timesteps must be >= 1")
        if not isinstance(self.policy, str):
            raise ConfigError(f"{w}: policy must be a name such as 'MlpPolicy', got {self.policy!r}")
        for name in ("policy_kwargs", "env_kwargs", "algo_kwargs"):
            v = getattr(self, name)
            if not isinstance(v, Mapping):
                raise ConfigError(f"{w}: {name} must be a mapping, got {v!r}")
            setattr(self, name, _coerce(f"{w}: {name}", dict(v)))
        if self.vec_env_wrapper is not None:
            from lce_jump_env.control.features import parse_wrappers

            try:
                parse_wrappers(self.vec_env_wrapper)
            except (ValueError, TypeError) as e:
                raise ConfigError(f"{w}: {e}") from None
        bad = sorted(set(self.policy_kwargs) - set(POLICY_KWARGS))
        if bad:
            raise ConfigError(f"{w}: unknown policy_kwargs {bad}; valid: {list(POLICY_KWARGS)}")
        if self.normalize is True:
            self.normalize = {}
        elif self.normalize is False:
            self.normalize = None
        if self.normalize is not None:
            if not isinstance(self.normalize, Mapping):
                raise ConfigError(f"{w}: normalize must be true, false or a mapping of "
                                  f"VecNormalize keywords, got {self.normalize!r}")
            self.normalize = _coerce(f"{w}: normalize", dict(self.normalize))
            bad = sorted(set(self.normalize) - set(NORMALIZE_KWARGS))
            if bad:
                raise ConfigError(f"{w}: unknown normalize keys {bad}; valid: {list(NORMALIZE_KWARGS)}")
        valid = sorted(set(inspect.signature(cls.__init__).parameters) - {"self", *RESERVED})
        bad = sorted(set(self.algo_kwargs) - set(valid))
        if bad:
            raise ConfigError(f"{w}: unknown key(s) {bad}. Valid keys: {list(ZOO_KEYS)} and the "
                              f"{cls.__name__} keywords {valid}")
        for k, v in self.algo_kwargs.items():
            if isinstance(v, str):
                if v.startswith("lin_"):
                    _number(f"{w}: {k} (schedule {v!r})", v[4:])
                elif k not in STRING_KWARGS:
                    raise ConfigError(f"{w}: {k} = {v!r} is not a number")
        for k, v in self.algo_kwargs.items():
            if k in COUNT_KWARGS:
                lo = COUNT_KWARGS[k]
                if k == "train_freq" and isinstance(v, list):
                    if len(v) != 2 or v[1] not in ("step", "episode"):
                        raise ConfigError(f"{w}: train_freq must be a whole number or "
                                          f"[n, 'step' | 'episode'], got {v!r}")
                    v = v[0]
                n = _number(f"{w}: {k}", v, integer=True)
                if n < lo and not (k == "gradient_steps" and n == -1):
                    raise ConfigError(f"{w}: {k} must be a whole number >= {lo}, got {v!r}")
                self.algo_kwargs[k] = n if k != "train_freq" else self.algo_kwargs[k]
            elif k in UNIT_KWARGS and not isinstance(v, str):
                x = _number(f"{w}: {k}", v)
                if not 0 < x <= 1 and not (k == "gae_lambda" and x == 0):
                    raise ConfigError(f"{w}: {k} must lie in (0, 1], got {v!r}")

    def model_kwargs(self) -> dict[str, Any]:
        """Keywords for the SB3 constructor (schedules, activation functions resolved)."""
        kw: dict[str, Any] = {}
        for k, v in self.algo_kwargs.items():
            if isinstance(v, str) and v.startswith("lin_"):
                v = linear_schedule(float(v[4:]))
            elif k == "train_freq" and isinstance(v, list):
                v = tuple(v)
            kw[k] = v
        pk = dict(self.policy_kwargs)
        if isinstance(pk.get("activation_fn"), str):
            import torch.nn as nn

            name = pk["activation_fn"].split(".")[-1]
            if not hasattr(nn, name):
                raise ConfigError(f"policy_kwargs.activation_fn: torch.nn has no {name!r}")
            pk["activation_fn"] = getattr(nn, name)
        if pk:
            kw["policy_kwargs"] = pk
        return kw

    def to_block(self) -> dict[str, Any]:
        """The RL Zoo block (``{env_id: {...}}``) this config reads back from."""
        d = asdict(self)
        block = {k: d[k] for k in ZOO_KEYS if k not in ("normalize", "vec_env_wrapper")}
        if self.vec_env_wrapper is not None:
            block["vec_env_wrapper"] = self.vec_env_wrapper
        block["normalize"] = False if self.normalize is None else dict(self.normalize)
        block.update(d["algo_kwargs"])
        return {self.env_id: block}


def load_config(path: str | Path, algo: str, env_id: str,
                overrides: Mapping[str, Any] | None = None) -> TrainConfig:
    """Read the block of ``env_id`` from the YAML file ``path`` into a :class:`TrainConfig`.

    ``overrides`` (e.g. from the command line) replace keys of the block before validation.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} not found")
    data = read_yaml(path)
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: expected a mapping of env ids to blocks, got {type(data).__name__}")
    if env_id not in data:
        raise ConfigError(f"{path}: no block for env id {env_id!r}; blocks: {sorted(data)}")
    block = data[env_id]
    if not isinstance(block, Mapping):
        raise ConfigError(f"{path}: the block of {env_id!r} must be a mapping, got {block!r}")
    block = dict(block)
    strings = yaml11_strings(block)
    if strings:
        warnings.warn(f"{path}: {env_id}: {', '.join(strings)} read as numbers, but YAML 1.1 "
                      f"(PyYAML, so RL Zoo) reads them as strings and RL Zoo fails on them; write "
                      f"a dot and a signed exponent (3.0e+5) or the plain number (300000)",
                      ConfigWarning, stacklevel=2)
    block.update(overrides or {})
    top = {k: block.pop(k) for k in ZOO_KEYS if k in block}
    try:
        return TrainConfig(algo=algo, env_id=env_id, algo_kwargs=block, **top)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None
