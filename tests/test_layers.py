"""The layers of ``lce_jump_env`` (issue 13): every import points down the table below, never
up; the package's import graph has no cycle; no module but the numba kernels is over 800 lines.

The imports are read from the source with ``ast`` (:mod:`importgraph`, every import, at module
level or inside a function)."""

from __future__ import annotations

from importgraph import ROOT, _cycles, _graph

#: The layers, lowest first: a module may import its own layer and the layers above it in this
#: list, never one below. A module belongs to the first entry that is its name or a package
#: above it.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("simulator", ("lce_jump_env.params", "lce_jump_env.physics", "lce_jump_env.simulate",
                   "lce_jump_env.series", "lce_jump_env.plant", "lce_jump_env.distributed",
                   "lce_jump_env.version")),
    ("analysis", ("lce_jump_env.analysis",)),
    ("envs", ("lce_jump_env.envs",)),
    # the run-time controllers: they step copies of the plant and read the envs' settings
    ("control", ("lce_jump_env.control",)),
    ("report", ("lce_jump_env.report",)),
    # the package itself is the facade: it registers the env ids and gives load_policy
    ("cli", ("lce_jump_env.cli", "lce_jump_env")),
)

#: The most lines of a module; the numba kernels stay in one module (numba's cache=True).
MAX_LINES = 800
EXEMPT = {"lce_jump_env/physics.py": "every numba kernel, in one module for numba's cache"}


def layer_of(mod: str) -> int | None:
    """Index of ``mod``'s layer in :data:`LAYERS` (None: not of ``lce_jump_env``)."""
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
    missing = [m for m in _library_graph() if layer_of(m) is None]
    assert not missing, f"modules in no layer (add them to LAYERS): {missing}"
    assert layer_of("lce_jump_env.analysis.sweeps") == 1
    assert layer_of("lce_jump_env.envs.env") == 2 and layer_of("lce_jump_env.control.mpc") == 3
    assert layer_of("lce_jump_env") == len(LAYERS) - 1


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
    assert layer_of("lce_jump_env.envs.core") < layer_of("lce_jump_env.control.policies")


def test_the_library_has_no_import_cycle():
    assert _cycles(_library_graph()) == []


def test_no_module_but_the_kernels_is_over_the_size_limit():
    sizes = {}
    for f in sorted((ROOT / "lce_jump_env").rglob("*.py")):
        rel = f.relative_to(ROOT).as_posix()
        n = len(f.read_text().splitlines())
        if n > MAX_LINES and rel not in EXEMPT:
            sizes[rel] = n
    assert not sizes, f"modules over {MAX_LINES} lines (split them along a seam): {sizes}"
