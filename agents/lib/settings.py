"""Frozen settings dataclasses (``FVIConfig``, ``DistillConfig``) read back from their JSON."""

from __future__ import annotations

import json
from dataclasses import MISSING, asdict, fields
from pathlib import Path
from typing import Any, Mapping, TypeVar

from lce_jump_env.params import check_number

__all__ = ["settings_from_dict", "check_same_run", "open_run", "run_meta", "check_fitting_settings",
           "save_generator", "restore_generator"]

T = TypeVar("T")


def settings_from_dict(cls: type[T], d: Mapping[str, Any]) -> T:
    """``cls(**d)``, or a ``ValueError`` naming the keys ``cls`` does not have; lists (as JSON
    writes tuples) become tuples where the field's default is a tuple."""
    fs = {f.name: f for f in fields(cls)}
    bad = sorted(set(d) - set(fs))
    if bad:
        raise ValueError(f"unknown {cls.__name__} keys {bad}; valid: {sorted(fs)}")
    kw = dict(d)
    for k, v in kw.items():
        if isinstance(v, list) and fs[k].default is not MISSING and isinstance(fs[k].default, tuple):
            kw[k] = tuple(v)
    return cls(**kw)


def check_same_run(cfg: Any, cpath: Path, out: Path, free: tuple[str, ...] = ("rounds",)) -> None:
    """Raise a ``ValueError`` when the run folder ``out`` was started with settings other than
    ``cfg`` (its ``config.json`` at ``cpath``), apart from the fields ``free``, which a rerun may
    change to continue the run."""
    if not cpath.is_file():
        return
    old = settings_from_dict(type(cfg), json.loads(cpath.read_text()))
    if {k: v for k, v in asdict(old).items() if k not in free} != \
            {k: v for k, v in asdict(cfg).items() if k not in free}:
        raise ValueError(f"{out} holds a run with other settings ({cpath}); use another "
                         "--out or the same settings")


def open_run(cfg: Any, out: str | Path) -> tuple[Path, Path, Path, dict[str, Any] | None]:
    """``(out, config.json, meta.json, finished)`` of a round-based run folder (``agents.fvi``,
    ``agents.fqi``, ``agents.tabulate``): the folder is made, other settings than ``cfg`` are
    refused (:func:`check_same_run`), and ``finished`` is the run's ``meta`` when it already has
    ``cfg.rounds`` rounds (nothing to add; a run killed after its last round, whose ``meta``
    has no final status, is marked finished then), else ``None``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cpath, mpath = out / "config.json", out / "meta.json"
    check_same_run(cfg, cpath, out)
    if mpath.is_file():
        meta = json.loads(mpath.read_text())
        if cfg.rounds <= len(meta["rounds"]):
            if meta.get("status") != "finished":  # killed between rounds: nothing is missing
                meta["status"] = "finished"
                evals = [r["eval_success"] for r in meta["rounds"] if "eval_success" in r]
                if evals:
                    meta.setdefault("best_eval_success", max(evals))
                from .metrics import strict_json
                from .provenance import atomic_write

                with atomic_write(mpath, "w") as f:
                    f.write(strict_json(meta, indent=2))
            return out, cpath, mpath, meta
    return out, cpath, mpath, None


def save_generator(gen: Any, out: Path) -> None:
    """Keep a torch generator's state in the run folder ``out`` (``rng.pt``), after a round."""
    from .provenance import save_torch

    save_torch(gen.get_state(), out / "rng.pt")


def restore_generator(gen: Any, out: Path) -> None:
    """Set ``gen`` to the state :func:`save_generator` kept in ``out``, so that a resumed run
    draws what an uninterrupted one would; a folder without ``rng.pt`` (older runs) leaves it."""
    import torch

    if (out / "rng.pt").is_file():
        gen.set_state(torch.load(out / "rng.pt", weights_only=True))


def run_meta(mpath: Path, algo: str, env_id: str, command: str, **versions: Any) -> dict[str, Any]:
    """The ``meta`` of a round-based run: the saved one (continuing), or a new one with no
    rounds and the provenance (:func:`agents.lib.provenance.provenance` of ``versions``); the
    ``command`` of this invocation appended to its ``commands``."""
    from .provenance import provenance

    meta: dict[str, Any] = json.loads(mpath.read_text()) if mpath.is_file() else {
        "algo": algo, "env_id": env_id, "rounds": [], "wall_seconds_total": 0.0,
        **provenance(**versions)}
    meta.setdefault("commands", []).append(command)
    return meta


#: the settings that every fitted-iteration config (``FVIConfig``, ``FQIConfig``) has: counts
#: of at least 1, and seeds of at least 0
FIT_COUNTS = ("rounds", "iters_first", "iters", "epochs", "batch_size", "hidden",
              "n_random_envs", "n_policy_envs", "eval_episodes")
FIT_SEEDS = ("seed", "eval_seed")


def check_fitting_settings(cfg: Any) -> None:
    """Check the shared settings of a fitted-iteration config: ``env_id`` a string, the counts
    integers >= 1, the seeds >= 0, ``explore_eps`` in [0, 1], ``lr > 0``, ``gamma`` in (0, 1);
    each error names ``<Class>.<field>``."""
    name = type(cfg).__name__
    if not isinstance(cfg.env_id, str):
        raise TypeError(f"{name}.env_id must be an env id string, got {cfg.env_id!r}")
    for f in FIT_COUNTS:
        check_number(f"{name}.{f}", getattr(cfg, f), integer=True, low=1)
    for f in FIT_SEEDS:
        check_number(f"{name}.{f}", getattr(cfg, f), integer=True, low=0)
    check_number(f"{name}.explore_eps", cfg.explore_eps, low=0, high=1)
    check_number(f"{name}.lr", cfg.lr, low=0, strict=True)
    if not 0 < check_number(f"{name}.gamma", cfg.gamma) < 1:
        raise ValueError(f"{name}.gamma must lie in (0, 1), got {cfg.gamma!r}")


def load_settings_file(path: str | None, what: str) -> dict[str, Any]:
    """The ``what`` settings (a config class's name, for the errors) of a YAML file: a flat
    mapping, or the RL Zoo layout (one block under the env id, which becomes ``env_id``)."""
    if path is None:
        return {}
    from lce_jump_env.control.folder import read_yaml

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"config {path!r} not found")
    d = read_yaml(p) or {}
    if not isinstance(d, dict):
        raise ValueError(f"{path}: expected a mapping of {what} settings, got "
                         f"{type(d).__name__}")
    if len(d) == 1:  # the RL Zoo layout: one block under the env id
        (key, block), = d.items()
        if isinstance(block, dict) and "env_id" not in block and "-v" in str(key):
            return {"env_id": str(key), **block}
    return d
