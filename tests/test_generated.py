"""Generated code is current: the unrolled DOP853 block of physics.py is what its generator writes."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _generator():
    spec = importlib.util.spec_from_file_location("gen_dop853", ROOT / "tools" / "gen_dop853.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.nojit
def test_the_dop853_block_is_what_the_generator_writes():
    gen = _generator()
    text = gen.PHYSICS.read_text()
    assert text.count(gen.BEGIN) == 1 and text.count(gen.END) == 1
    _, block, _ = gen.split(text)
    assert block == gen.generate(), "run python tools/gen_dop853.py"
    assert gen.main(["--check"]) == 0


@pytest.mark.nojit
def test_the_block_holds_the_four_unrolled_kernels_and_nothing_else():
    gen = _generator()
    _, block, _ = gen.split(gen.PHYSICS.read_text())
    defs = [line.split("(")[0][4:] for line in block.splitlines() if line.startswith("def ")]
    assert defs == ["_dop853_step_t", "_dop853_dense_t", "_dop853_step_s", "_dop853_dense_s"]


@pytest.mark.nojit
def test_the_check_fails_on_an_edited_block(tmp_path, monkeypatch):
    gen = _generator()
    text = gen.PHYSICS.read_text()
    edited = text.replace("t + 0.05260015195876773 * h", "t + 0.0526 * h", 1)
    assert edited != text
    fake = tmp_path / "physics.py"
    fake.write_text(edited)
    monkeypatch.setattr(gen, "PHYSICS", fake)
    assert gen.main(["--check"]) == 1
    assert gen.main([]) == 0
    assert fake.read_text() == text
