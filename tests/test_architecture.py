"""The import structure, read from the source with ``ast`` (every import, at module level or
inside a function): ``agents/`` uses only the public surface of ``lce_jump_env``, and the
import graph of both packages has no cycle. The walker is :mod:`importgraph`; the layers of
``lce_jump_env`` are checked in ``test_layers.py``."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import lce_jump_env
from importgraph import PACKAGES, ROOT, _cycles, _graph, _imports, _modules  # noqa: F401

#: cycles that remain, each with the reason; a new cycle fails the test, and so does a listed
#: one that is gone (remove it here then)
KNOWN_CYCLES: dict[frozenset[str], str] = {}


def test_the_walker_sees_every_kind_of_import():
    g = _graph()
    assert "lce_jump_env.physics" in g["lce_jump_env.plant"]  # from . import physics as K
    assert "lce_jump_env.plant" in g["lce_jump_env.control.mpc"]  # from lce_jump_env.plant import ...
    assert "lce_jump_env.control.tasks" in g["lce_jump_env.control.mpc"]  # from .tasks import ...
    assert "lce_jump_env.control.mpc" in g["agents.imitate"]  # from lce_jump_env.control import mpc
    assert "lce_jump_env.control.lookahead" in g["agents.fvi"]
    assert "lce_jump_env.envs.render" in g["lce_jump_env.envs.batch"]  # an import inside a method
    assert "lce_jump_env.series" in g["lce_jump_env.plant"]  # from .series import ...
    assert "lce_jump_env.physics" in g["lce_jump_env.analysis.periods"]  # from .. import physics
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_every_import_of_the_packages_names_a_module_that_exists():
    """An import inside a function runs only when it is called: a path that a move broke
    (``from .lib.mpc`` inside ``agents.lib``) is found here, not by the test that calls it."""
    mods = _modules()
    bad = [f"{path.relative_to(ROOT)}:{line}: {base}"
           for mod, path in mods.items() for base, _, line in _imports(mod, path)
           if base.split(".")[0] in PACKAGES and base not in mods]
    assert not bad, "imports of modules that do not exist:\n" + "\n".join(bad)


def test_agents_use_only_the_public_surface_of_the_library():
    bad = []
    for mod, path in _modules().items():
        if not mod.startswith("agents"):
            continue
        for base, names, line in _imports(mod, path):
            where = f"{path.relative_to(ROOT)}:{line}"
            if base == "lce_jump_env.physics" or (base == "lce_jump_env" and "physics" in names):
                bad.append(f"{where}: imports lce_jump_env.physics (use lce_jump_env.BalloonBatch)")
            if base.split(".")[0] in PACKAGES:
                bad += [f"{where}: imports the private name {n} from {base}" for n in names
                        if n.startswith("_")]
    assert not bad, "\n".join(bad)


def test_the_import_graph_has_no_cycle():
    found = {frozenset(c): c for c in _cycles(_graph())}
    new = [c for k, c in found.items() if k not in KNOWN_CYCLES]
    gone = [sorted(k) for k in KNOWN_CYCLES if k not in found]
    assert not new, f"import cycles: {new}"
    assert not gone, f"listed cycles that are gone (remove them from KNOWN_CYCLES): {gone}"


@pytest.mark.nojit
def test_no_shims_are_left():
    """0.2.0 removed the old import paths: no module of either package warns of a deprecation
    or forwards names to another module from a module ``__getattr__`` (the lazy builders of
    optional-dependency classes and the package root's lazy controllers remain), and the
    former paths are gone."""
    import importlib

    bad = []
    for mod, path in _modules().items():
        src = path.read_text()
        if "DeprecationWarning" in src:
            bad.append(f"{mod}: warns of a deprecation")
        for n in ast.parse(src, str(path)).body:
            if isinstance(n, ast.FunctionDef) and n.name == "__getattr__":
                body = ast.get_source_segment(src, n)
                if "import_module" in body or "moved" in body:
                    bad.append(f"{mod}: forwards names in __getattr__")
    assert not bad, "shims left:\n" + "\n".join(bad)
    for old in ("lce_jump_env.env", "lce_jump_env.sweeps", "agents.controllers", "agents.mpc",
                "agents.lib.compat", "lce_jump_env._moved"):
        with pytest.raises(ModuleNotFoundError):
            importlib.import_module(old)


# ---------------------------------------------------------------------------- agents' layers
#: the scripts of ``agents/`` (``python -m agents.<name>``): the modules with an
#: ``if __name__ == "__main__"`` block or a module-level ``main(argv)``; they import the library
#: (``agents.lib``) and ``lce_jump_env``, never each other
SCRIPTS = frozenset({"agents.adapt_table", "agents.benchmark", "agents.cards", "agents.compare", "agents.curriculum", "agents.distill",
                     "agents.evaluate", "agents.fqi", "agents.fvi", "agents.imitate",
                     "agents.orbit_search", "agents.planner_cost", "agents.policies",
                     "agents.scan_table", "agents.tabulate", "agents.train",
                     "agents.train_cost",
                     "agents.tune"})
MAX_LINES = 800


def _is_script(path: Path) -> bool:
    tree = ast.parse(path.read_text(), str(path))
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == "main":
            return True
        if isinstance(node, ast.If) and isinstance(node.test, ast.Compare) and \
                isinstance(node.test.left, ast.Name) and node.test.left.id == "__name__" and \
                any(isinstance(c, ast.Constant) and c.value == "__main__"
                    for c in node.test.comparators):
            return True
    return False


def _agents_modules() -> dict[str, Path]:
    return {m: p for m, p in _modules().items() if m.split(".")[0] == "agents"}


def test_the_scripts_are_the_modules_with_an_entry_point():
    found = {m for m, p in _agents_modules().items() if _is_script(p)}
    assert found == SCRIPTS, (f"scripts by their entry point: {sorted(found)}; listed: "
                              f"{sorted(SCRIPTS)}")
    assert _is_script(ROOT / "agents" / "train.py")


def test_no_script_imports_another_script():
    g = _graph()
    bad = [f"{m} imports {t}" for m in sorted(SCRIPTS) for t in sorted(g[m]) if t in SCRIPTS]
    assert not bad, "\n".join(bad)


def test_scripts_import_only_the_library_of_agents():
    g = _graph()
    bad = [f"{m} imports {t}" for m in sorted(SCRIPTS) for t in sorted(g[m])
           if t.split(".")[0] == "agents" and not t.startswith("agents.lib")]
    assert not bad, "\n".join(bad)


def test_the_library_imports_no_script_and_nothing_outside_it():
    g = _graph()
    lib = [m for m in g if m == "agents.lib" or m.startswith("agents.lib.")]
    assert "agents.lib.episodes" in lib and "agents.lib.registry" in lib
    bad = [f"{m} imports {t}" for m in sorted(lib) for t in sorted(g[m])
           if t.split(".")[0] == "agents" and not t.startswith("agents.lib")]
    assert not bad, "\n".join(bad)


def test_the_top_level_of_agents_is_scripts():
    top = {m for m in _agents_modules() if m.count(".") == 1 and not m.startswith("agents.lib")}
    assert top - SCRIPTS == set(), "a library module outside agents/lib"


def test_the_package_does_not_import_agents():
    """The installed package stands alone: nothing in ``lce_jump_env`` imports ``agents``."""
    g = _graph()
    bad = [f"{m} imports {t}" for m in sorted(g) if m.split(".")[0] == "lce_jump_env"
           for t in sorted(g[m]) if t.split(".")[0] == "agents"]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("pkg", ["agents"])
def test_no_module_is_over_800_lines(pkg):
    long = {m: n for m, p in _modules().items() if m.split(".")[0] == pkg
            and (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines: {long}"


def test_every_shipped_model_loads_without_a_deprecation_warning():
    """The shipped model folders name no module path of ``agents`` in a pickle (checked when the
    library moved: SB3's ``data`` holds SB3 and gymnasium classes only, ``best_value.pt`` a
    state dict); the wrapper name of their ``config.yaml`` (``agents.features.*``) is a config
    name, found without importing the old path."""
    import warnings

    pytest.importorskip("torch")

    folders = sorted(d for d in (ROOT / "lce_jump_env" / "models").iterdir()
                     if (d / "model.zip").is_file() or (d / "model.json").is_file())
    assert len(folders) >= 10
    with warnings.catch_warnings():
        warnings.filterwarnings("error", "agents", DeprecationWarning)  # ours (not a library's)
        for d in folders:
            pol = lce_jump_env.load_policy(d)
            assert pol.env_id.startswith("LCEBalloonJump")


def test_a_scripts_command_line_is_quoted_for_a_shell():
    import shlex

    from agents.lib.provenance import command_line

    cmd = command_line("agents.fvi", ["--out", "runs/a b", "--set", 'orbit={"period": 2}'])
    assert cmd.startswith("python -m agents.fvi ")
    assert shlex.split(cmd)[3:] == ["--out", "runs/a b", "--set", 'orbit={"period": 2}']
