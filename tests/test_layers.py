"""The layers of ``lce_jump_env`` (issue 13): every import points down the table below, never
up; the package's import graph has no cycle; no module but the numba kernels is over 800 lines;
the former flat module paths are shims that warn, give the same objects and are imported by no
module of the project.

The imports are read from the source with ``ast`` (:mod:`importgraph`, every import, at module
level or inside a function)."""

from __future__ import annotations

import importlib
import sys
import warnings

import pytest
from importgraph import ROOT, _cycles, _graph, _imports

#: The layers, lowest first: a module may import its own layer and the layers above it in this
#: list, never one below. A module belongs to the first entry that is its name or a package
#: above it.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("simulator", ("lce_jump_env.params", "lce_jump_env.physics", "lce_jump_env.simulate",
                   "lce_jump_env.series", "lce_jump_env.plant", "lce_jump_env.distributed")),
    ("analysis", ("lce_jump_env.analysis",)),
    # the package itself registers the env ids (lce_jump_env/__init__.py imports envs.tasks)
    ("envs", ("lce_jump_env.envs", "lce_jump_env")),
    ("report", ("lce_jump_env.report",)),
    ("cli", ("lce_jump_env.cli",)),
)

#: The former flat paths: shims over the new modules (lce_jump_env._moved); outside the layers.
SHIMS = ("lce_jump_env.env", "lce_jump_env.vector", "lce_jump_env.sb3", "lce_jump_env.tasks",
         "lce_jump_env.render", "lce_jump_env.batch", "lce_jump_env.sweeps",
         "lce_jump_env.orbits", "lce_jump_env.transients", "lce_jump_env.plots",
         "lce_jump_env.paper", "lce_jump_env.transients_report", "lce_jump_env.analysis_cli",
         "lce_jump_env.bench", "lce_jump_env.bench_env", "lce_jump_env.bench_ray")
SHIM_MACHINERY = "lce_jump_env._moved"

#: The most lines of a module; the numba kernels stay in one module (numba's cache=True).
MAX_LINES = 800
EXEMPT = {"lce_jump_env/physics.py": "every numba kernel, in one module for numba's cache"}


def layer_of(mod: str) -> int | None:
    """Index of ``mod``'s layer in :data:`LAYERS` (None: a shim or not of ``lce_jump_env``)."""
    if mod in SHIMS or mod == SHIM_MACHINERY:
        return None
    best = None
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (mod == p or mod.startswith(p + ".")) and (best is None or len(p) > best[1]):
                best = (i, len(p))
    return None if best is None else best[0]


def _library_graph() -> dict[str, set[str]]:
    return {m: {t for t in ts if t.startswith("lce_jump_env")}
            for m, ts in _graph().items() if m.startswith("lce_jump_env")}


def test_every_module_has_a_layer():
    missing = [m for m in _library_graph() if layer_of(m) is None and m not in SHIMS
               and m != SHIM_MACHINERY]
    assert not missing, f"modules in no layer (add them to LAYERS): {missing}"
    assert layer_of("lce_jump_env.analysis.sweeps") == 1
    assert layer_of("lce_jump_env.envs.env") == 2 and layer_of("lce_jump_env") == 2
    assert layer_of("lce_jump_env.env") is None


def test_imports_point_down_the_layers():
    bad = []
    for mod, targets in sorted(_library_graph().items()):
        lm = layer_of(mod)
        if lm is None:
            continue
        for t in sorted(targets):
            lt = layer_of(t)
            if lt is not None and lt > lm:
                bad.append(f"{mod} ({LAYERS[lm][0]}) imports {t} ({LAYERS[lt][0]})")
    assert not bad, "back-edges between layers:\n" + "\n".join(bad)


def test_the_checker_sees_a_back_edge():
    assert layer_of("lce_jump_env.plant") < layer_of("lce_jump_env.analysis.periods")
    assert layer_of("lce_jump_env.report.reproduction") < layer_of("lce_jump_env.cli.reproduce")


def test_the_library_has_no_import_cycle():
    assert _cycles(_library_graph()) == []


def test_no_module_imports_a_former_path():
    bad = [f"{m} imports {t}" for m, ts in sorted(_graph().items())
           if m not in SHIMS and m != SHIM_MACHINERY for t in sorted(ts) if t in SHIMS]
    assert not bad, "imports of deprecated paths (use the new modules):\n" + "\n".join(bad)


def test_no_test_imports_a_former_path():
    """The suite imports the new modules (only this file imports the former paths, on purpose)."""
    bad = []
    for f in sorted((ROOT / "tests").glob("*.py")):
        if f.name == "test_layers.py":
            continue
        mod = f"tests.{f.stem}"
        for base, names, line in _imports(mod, f):
            hits = [base] if base in SHIMS else [f"{base}.{n}" for n in names if f"{base}.{n}" in SHIMS]
            bad += [f"tests/{f.name}:{line}: imports {h}" for h in hits]
    assert not bad, "\n".join(bad)


def test_no_module_but_the_kernels_is_over_the_size_limit():
    sizes = {}
    for f in sorted((ROOT / "lce_jump_env").rglob("*.py")):
        rel = f.relative_to(ROOT).as_posix()
        n = len(f.read_text().splitlines())
        if n > MAX_LINES and rel not in EXEMPT:
            sizes[rel] = n
    assert not sizes, f"modules over {MAX_LINES} lines (split them along a seam): {sizes}"


@pytest.mark.nojit
@pytest.mark.parametrize("old, name, new", [
    ("lce_jump_env.env", "LCEBalloonJumpEnv", "lce_jump_env.envs.env"),
    ("lce_jump_env.env", "EnvSettings", "lce_jump_env.envs.core"),
    ("lce_jump_env.vector", "make_sb3_vec_env", "lce_jump_env.envs.vector"),
    ("lce_jump_env.tasks", "VARIANTS", "lce_jump_env.envs.tasks"),
    ("lce_jump_env.sweeps", "bifurcation", "lce_jump_env.analysis.sweeps"),
    ("lce_jump_env.sweeps", "_encode", "lce_jump_env.analysis.cache"),
    ("lce_jump_env.sweeps", "_integrate_rows", "lce_jump_env.analysis.runs"),
    ("lce_jump_env.analysis_cli", "_Reproduction", "lce_jump_env.report.reproduction"),
    ("lce_jump_env.analysis_cli", "PAPER_EXAMPLES", "lce_jump_env.report.paper"),
    ("lce_jump_env.analysis_cli", "cmd_bifurcation", "lce_jump_env.cli.sweeps"),
    ("lce_jump_env.transients_report", "write_section", "lce_jump_env.report.transients"),
    ("lce_jump_env.bench_env", "main", "lce_jump_env.cli.bench_env"),
])
def test_a_former_path_warns_and_gives_the_same_object(old, name, new):
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=f"{old} is deprecated.*{new.split('.')[1]}"):
        mod = importlib.import_module(old)
    assert getattr(mod, name) is getattr(importlib.import_module(new), name)


@pytest.mark.nojit
def test_every_former_path_still_imports():
    for old in SHIMS:
        sys.modules.pop(old, None)
        with warnings.catch_warnings(record=True) as got:
            warnings.simplefilter("always")
            importlib.import_module(old)
        assert [w for w in got if issubclass(w.category, DeprecationWarning)], old


@pytest.mark.nojit
def test_the_old_env_import_warns():
    sys.modules.pop("lce_jump_env.env", None)
    with pytest.warns(DeprecationWarning, match="lce_jump_env.envs.env"):
        from lce_jump_env.env import LCEBalloonJumpEnv
    from lce_jump_env.envs.env import LCEBalloonJumpEnv as new

    assert LCEBalloonJumpEnv is new
