"""The former flat module paths (``lce_jump_env.env``, ``lce_jump_env.sweeps``, ...) as thin
shims: each warns once, on import, with a :class:`DeprecationWarning` naming the new module, and
re-exports the new modules' names (private ones included), so old imports give the same
objects. They are kept for this release and removed in the next; nothing in the package
imports them."""

from __future__ import annotations

import importlib
import warnings
from typing import Any

#: old module -> the modules its names now live in (the first is the one to import from)
MOVED: dict[str, tuple[str, ...]] = {
    "lce_jump_env.env": ("lce_jump_env.envs.env", "lce_jump_env.envs.core"),
    "lce_jump_env.vector": ("lce_jump_env.envs.vector",),
    "lce_jump_env.sb3": ("lce_jump_env.envs.sb3",),
    "lce_jump_env.tasks": ("lce_jump_env.envs.tasks",),
    "lce_jump_env.render": ("lce_jump_env.envs.render",),
    "lce_jump_env.batch": ("lce_jump_env.envs.batch",),
    "lce_jump_env.sweeps": ("lce_jump_env.analysis.sweeps", "lce_jump_env.analysis.runs",
                            "lce_jump_env.analysis.cache"),
    "lce_jump_env.orbits": ("lce_jump_env.analysis.orbits",),
    "lce_jump_env.transients": ("lce_jump_env.analysis.transients",),
    "lce_jump_env.plots": ("lce_jump_env.analysis.plots",),
    "lce_jump_env.paper": ("lce_jump_env.report.paper",),
    "lce_jump_env.transients_report": ("lce_jump_env.report.transients",
                                       "lce_jump_env.cli.transients"),
    "lce_jump_env.analysis_cli": ("lce_jump_env.cli.sweeps", "lce_jump_env.cli.reproduce",
                                  "lce_jump_env.report.reproduction"),
    "lce_jump_env.bench": ("lce_jump_env.cli.bench",),
    "lce_jump_env.bench_env": ("lce_jump_env.cli.bench_env",),
    "lce_jump_env.bench_ray": ("lce_jump_env.cli.bench_ray",),
}


def moved(old: str) -> dict[str, Any]:
    """Warn that ``old`` moved; the namespace of its new modules (the first one's names win)."""
    new = MOVED[old]
    warnings.warn(f"{old} is deprecated and will be removed in the next release: import "
                  f"from {' / '.join(new)} instead", DeprecationWarning, stacklevel=3)
    ns: dict[str, Any] = {}
    for name in reversed(new):
        ns.update({k: v for k, v in vars(importlib.import_module(name)).items()
                   if not (k.startswith("__") and k.endswith("__"))})
    return ns
