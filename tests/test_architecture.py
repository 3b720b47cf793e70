"""The import structure, read from the source with ``ast`` (every import, at module level or
inside a function): ``agents/`` uses only the public surface of ``lce_jump_env``, and the
import graph of both packages has no cycle. The walker is :mod:`importgraph`; the layers of
``lce_jump_env`` are checked in ``test_layers.py``."""

from __future__ import annotations

import pytest
from importgraph import PACKAGES, ROOT, _cycles, _graph, _imports, _modules  # noqa: F401

#: cycles that remain, each with the reason; a new cycle fails the test, and so does a listed
#: one that is gone (remove it here then)
KNOWN_CYCLES: dict[frozenset[str], str] = {}


def test_the_walker_sees_every_kind_of_import():
    g = _graph()
    assert "lce_jump_env.physics" in g["lce_jump_env.plant"]  # from . import physics as K
    assert "lce_jump_env.plant" in g["agents.mpc"]  # from lce_jump_env.plant import ...
    assert "agents.lib.tasks" in g["agents.mpc"]  # from .lib.tasks import ...
    assert "agents.lib.lookahead" in g["agents.fvi"]
    assert "lce_jump_env.envs.render" in g["lce_jump_env.envs.batch"]  # an import inside a method
    assert "lce_jump_env.series" in g["lce_jump_env.plant"]  # from .series import ...
    assert "lce_jump_env.physics" in g["lce_jump_env.analysis.periods"]  # from .. import physics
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


@pytest.mark.parametrize("name", ["lce_jump_env.envs.env:BatchCore", "lce_jump_env.envs.env:OBS_CENTER",
                                  "agents.train:task_of", "agents.train:git_commit",
                                  "agents.imitate:expert_for", "agents.curriculum:StartSampler",
                                  "agents.fvi:FVIController", "agents.fvi:lqr_cost",
                                  "agents.mpc:_STATE_ARRAYS"])
def test_old_import_paths_still_work(name):
    import importlib

    mod, attr = name.split(":")
    assert getattr(importlib.import_module(mod), attr) is not None
