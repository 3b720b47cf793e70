"""What every run folder records of the code that made it: package version, git commit, Python."""

from __future__ import annotations

import platform
import subprocess
from pathlib import Path
from typing import Any

import lce_jump_env

__all__ = ["git_commit", "provenance"]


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
