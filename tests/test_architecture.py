"""The import structure, read from the source with ``ast`` (every import, at module level or
inside a function): ``agents/`` uses only the public surface of ``lce_jump_env``, and the
import graph of both packages has no cycle."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("lce_jump_env", "agents")

#: cycles that remain, each with the reason; a new cycle fails the test, and so does a listed
#: one that is gone (remove it here then)
KNOWN_CYCLES: dict[frozenset[str], str] = {}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = f.relative_to(ROOT).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


def _imports(mod: str, path: Path) -> list[tuple[str, list[str], int]]:
    """``(imported module, names, line)`` of every import of ``mod``, relative ones resolved."""
    is_pkg = path.name == "__init__.py"
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = mod.split(".") if is_pkg else mod.split(".")[:-1]
                pkg = pkg[:len(pkg) - (node.level - 1)]
                base = ".".join(pkg + ([base] if base else []))
            out.append((base, [a.name for a in node.names], node.lineno))
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        for base, names, _ in _imports(mod, path):
            targets = [f"{base}.{n}" for n in names if f"{base}.{n}" in mods]
            if len(targets) < len(names) or not names:  # names of the module itself
                targets.append(base)
            graph[mod] |= {t for t in targets if t in mods and t != mod}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle through every strongly connected component with more than one module
    (Tarjan), as the list of its modules."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    comps: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return comps


def test_the_walker_sees_every_kind_of_import():
    g = _graph()
    assert "lce_jump_env.physics" in g["lce_jump_env.plant"]  # from . import physics as K
    assert "lce_jump_env.plant" in g["agents.mpc"]  # from lce_jump_env.plant import ...
    assert "agents.lib.tasks" in g["agents.mpc"]  # from .lib.tasks import ...
    assert "agents.lib.lookahead" in g["agents.fvi"]
    assert "lce_jump_env.analysis" in g["lce_jump_env.plant"]  # an import inside a method
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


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


@pytest.mark.parametrize("name", ["lce_jump_env.env:BatchCore", "lce_jump_env.env:OBS_CENTER",
                                  "agents.train:task_of", "agents.train:git_commit",
                                  "agents.imitate:expert_for", "agents.curriculum:StartSampler",
                                  "agents.fvi:FVIController", "agents.fvi:lqr_cost",
                                  "agents.mpc:_STATE_ARRAYS"])
def test_old_import_paths_still_work(name):
    import importlib

    mod, attr = name.split(":")
    assert getattr(importlib.import_module(mod), attr) is not None
