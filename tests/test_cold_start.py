"""The one-time compile of the kernels: its message, the lock between processes, the benchmark.

The subprocess tests compile one small kernel (``hertz_force``) into an empty private
``NUMBA_CACHE_DIR``: a few seconds each.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numba
import pytest
from numba.core.caching import UserProvidedCacheLocator

from lce_jump_env import physics as ph
from lce_jump_env.cli import CLIError
from lce_jump_env.cli import cold_start as cs

ROOT = Path(__file__).resolve().parents[1]
SMALL = "import lce_jump_env.physics as ph; print(ph.hertz_force(1.0, 1.5, 2.0))"

pytestmark = pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"),
                                reason="the compile of the kernels")


def _env(cache: Path) -> dict[str, str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [os.environ.get("PYTHONPATH")] if p])
    return env


def _run_small(cache: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", SMALL], env=_env(cache), cwd=ROOT,
                          capture_output=True, text=True, timeout=120, check=True)


def test_message_on_a_cold_cache_and_not_on_a_warm_one(tmp_path):
    cold = _run_small(tmp_path)
    warm = _run_small(tmp_path)
    assert cold.stdout == warm.stdout == "1.1547005383792515\n"
    assert cold.stderr.count(cs.MESSAGE_START) == 1, cold.stderr
    assert cold.stderr.strip() == ph._MESSAGE
    assert cs.MESSAGE_START not in warm.stderr, warm.stderr


def test_message_once_per_process_and_only_for_the_kernels(monkeypatch, capsys):
    monkeypatch.setattr(ph, "_announced", False)
    listener = ph._CompileMessage()
    other = numba.njit(lambda x: x)
    listener.on_start(SimpleNamespace(data={"dispatcher": other}))
    assert capsys.readouterr().err == ""
    listener.on_start(SimpleNamespace(data={"dispatcher": ph.hertz_force}))
    listener.on_start(SimpleNamespace(data={"dispatcher": ph.radial_accel}))
    assert capsys.readouterr().err == ph._MESSAGE + "\n"


def test_a_second_process_waits_for_the_compiling_one(tmp_path, monkeypatch):
    """While another process holds the compile lock of the cache, a process that has to compile
    says that it waits, and compiles (or loads) only once the lock is free."""
    import fcntl

    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path))
    locator = UserProvidedCacheLocator.from_function(ph.hertz_force.py_func, ph.__file__)
    path = Path(locator.get_cache_path())
    path.mkdir(parents=True, exist_ok=True)
    with open(path / "lce_jump_env.compile.lock", "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        child = subprocess.Popen([sys.executable, "-c", SMALL], env=_env(tmp_path), cwd=ROOT,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            line = child.stderr.readline()
            assert line.strip() == ph._WAIT_MESSAGE
            time.sleep(0.5)
            assert child.poll() is None  # still waiting
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
    out, err = child.communicate(timeout=120)
    assert child.returncode == 0
    assert out == "1.1547005383792515\n"
    assert err.strip() == ph._MESSAGE  # it compiled after the lock was released


def test_the_benchmark_measures_cold_and_warm_runs(monkeypatch, capsys):
    monkeypatch.setitem(cs.CASES, "small", ("one small kernel", ["-c", SMALL]))
    rows = cs.measure(["small"], 1, ROOT)
    (row,) = rows
    assert row["message_cold"] and not row["message_warm"]
    assert row["cold"] > 0 and row["warm"] > 0 and len(row["cold_runs"]) == 1
    table = cs.format_table(rows, 1)
    assert "| one small kernel |" in table and "yes / no" in table


def test_the_benchmark_rejects_unknown_cases():
    args = SimpleNamespace(cases="env,nope", runs=3, root=None)
    with pytest.raises(CLIError, match="--cases"):
        cs.cmd_cold_start(args)
    with pytest.raises(CLIError, match="--runs"):
        cs.cmd_cold_start(SimpleNamespace(cases="env", runs=0, root=None))


def test_warmup_loads_or_compiles_the_kernels_of_the_env_the_vector_env_and_simulate():
    cs.warm_up()
    for kernel in (ph.serial_run_blocks, ph.vector_post, ph.copy_actions, ph.event_integrate,
                   ph.initial_mode):
        assert kernel.signatures, kernel.py_func.__name__
    # the reset (no action) and the step (a float32 action of the action space): one compile;
    # a caller's float64 action is a second one (stepped at float64, so not cast here)
    f32 = [sig for sig in ph.serial_run_blocks.signatures if str(sig[-1].dtype) == "float32"]
    assert len(f32) == 1, ph.serial_run_blocks.signatures
