"""What every run folder records of the code that made it (package version, git commit,
Python), how a run writes its files (:func:`atomic_write`), and the copy of a finished run's model
files (:func:`export_files`)."""

from __future__ import annotations

import json
import os
import platform
import secrets
import subprocess
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, Iterator, Sequence

import lce_jump_env

__all__ = ["git_commit", "provenance", "export_files", "command_line",
           "training_time", "BUDGET_MINUTES", "atomic_write", "TMP_SUFFIX", "remove_partial_files",
           "write_json", "save_torch", "save_npz"]

#: the name ending of the temporary file :func:`atomic_write` writes beside its target
TMP_SUFFIX = ".partial"

#: the issue's training budget of a shipped policy, wall minutes on the 2-core machine
BUDGET_MINUTES = 60.0


def git_commit() -> str:
    """The commit of the checkout the package runs from (``-dirty`` with local changes), or
    ``"unknown"`` outside a git checkout."""
    root = Path(lce_jump_env.__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    if out.returncode != 0:
        return "unknown"
    return out.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


def provenance(**versions: Any) -> dict[str, Any]:
    """``{"package_version", "git_commit", "python", **versions}``: the provenance of a run's
    ``meta.json`` (``versions``: the versions of the other libraries the run used, e.g.
    ``torch=torch.__version__``), in this order."""
    return {"package_version": lce_jump_env.__version__, "git_commit": git_commit(),
            "python": platform.python_version(), **versions}


@contextmanager
def atomic_write(path: str | Path, mode: str = "wb") -> Iterator[IO[Any]]:
    """An open temporary file beside ``path`` that replaces ``path`` whole when the block ends.

    The data are flushed to disk before the rename, so a process killed at any moment (SIGKILL,
    power loss) leaves either the old file or the new one, never a part of one. If the block
    raises, the temporary file is removed and ``path`` is left as it was. ``mode``: ``"wb"`` or
    ``"w"``. The folder is made if needed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}{TMP_SUFFIX}")
    # O_EXCL: never write into someone else's file; 0o666 less the umask, as open() would give
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    try:  # the rename itself reaches the disk with the folder's entry
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:  # a file system that cannot sync folders: the rename is still atomic
        pass


def write_json(path: str | Path, obj: Any) -> None:
    """``obj`` as strict JSON (``null`` for NaN), indented, replacing ``path`` whole."""
    from .metrics import strict_json

    with atomic_write(path, "w") as f:
        f.write(strict_json(obj, indent=2))


def save_torch(obj: Any, path: str | Path) -> None:
    """``torch.save(obj)`` replacing ``path`` whole."""
    import torch

    with atomic_write(path) as f:
        torch.save(obj, f)


def save_npz(path: str | Path, compressed: bool = False, **arrays: Any) -> None:
    """``np.savez`` (``np.savez_compressed``) of ``arrays`` replacing ``path`` whole."""
    import numpy as np

    with atomic_write(path) as f:
        (np.savez_compressed if compressed else np.savez)(f, **arrays)


def remove_partial_files(folder: str | Path) -> list[Path]:
    """Delete the temporary files that :func:`atomic_write` left in ``folder`` and its subfolders
    when its process was killed mid-write (the files they were to replace are whole); the list of
    what was removed."""
    gone = []
    for p in Path(folder).rglob(f".*{TMP_SUFFIX}*"):  # (np.savez may add ".npz")
        if p.is_file():
            p.unlink(missing_ok=True)
            gone.append(p)
    return gone


def export_files(run: str | Path, dest: str | Path, need: tuple[str, ...], script: str) -> Path:
    """Copy the files ``need`` of a finished run folder ``run`` to ``dest`` (what acting needs;
    the training data stay behind); a ``FileNotFoundError`` names what is missing."""
    import shutil

    run, dest = Path(run), Path(dest)
    missing = [f for f in need if not (run / f).is_file()]
    if missing:
        raise FileNotFoundError(f"{run} lacks {missing}: not a finished {script} run")
    dest.mkdir(parents=True, exist_ok=True)
    for f in need:
        shutil.copy2(run / f, dest / f)
    return dest


def command_line(module: str, argv: Sequence[str] | None = None) -> str:
    """The command that ran a script, for its run's ``meta.json``: ``python -m <module>`` and
    its arguments (``argv``, or the process's own), each quoted for a shell."""
    import shlex
    import sys

    args = sys.argv[1:] if argv is None else argv
    return f"python -m {module} " + " ".join(shlex.quote(a) for a in args)


def training_time(folder: str | Path) -> dict[str, Any]:
    """What training the model ``folder`` took, from the ``meta.json`` its run wrote:
    ``{"name", "algo", "policy", "minutes", "builds_on", "total_minutes"}``. A table
    (``agents.tabulate``) builds on the fvi value it looks ahead on (``value_from`` in its
    ``model.json``, found beside ``folder`` by name), so its total adds that model's time;
    ``policy`` is False for a planner (an fvi value, which simulates at run time). A
    ``FileNotFoundError`` or ``ValueError`` names a folder without a readable time."""
    d = Path(folder)
    try:
        meta = json.loads((d / "meta.json").read_text())
        secs = float(meta["wall_seconds_total"])
    except FileNotFoundError:
        raise FileNotFoundError(f"{d} has no meta.json: not a trained model folder") from None
    except (ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{d / 'meta.json'}: no readable wall_seconds_total ({e})") from None
    model = json.loads((d / "model.json").read_text()) if (d / "model.json").is_file() else {}
    algo = str(meta.get("algo", model.get("kind", "?")))
    out = {"name": d.name, "algo": algo, "minutes": secs / 60.0, "builds_on": None,
           "policy": (d / "model.zip").is_file() or model.get("kind") in ("fqi", "table")}
    total = secs / 60.0
    if model.get("kind") == "table" and model.get("value_from"):
        base = d.parent / Path(str(model["value_from"])).name
        if not (base / "meta.json").is_file():
            raise FileNotFoundError(f"{d}: the fvi value it builds on ({model['value_from']}) is "
                                    f"not beside it as {base.name}; its training time is unknown")
        total += training_time(base)["total_minutes"]
        out["builds_on"] = base.name
    out["total_minutes"] = total
    return out
