"""Issue 27, round 3: bounded resources of the simulator and the analysis commands, and a
newcomer's first contact. Each test backs a row of docs/hardening.md (Round 3)."""

from __future__ import annotations

import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import lce_jump_env as L
from lce_jump_env import physics as ph
from lce_jump_env.cli import main as cli
from lce_jump_env.params import as_state
from lce_jump_env.simulate import EVENT_RTOL

ROOT = Path(__file__).resolve().parent.parent


# ---------------------------------------------------------------- 13: the horizon, the events
def _kernel_run(t_end: float, max_steps: int):
    """The event kernel from the default start at I = 0.51, one call, every event kept."""
    p = L.BalloonParams(I=0.51).as_array()
    s = as_state(None)
    mode = np.zeros(2, dtype=np.int64)
    ph.initial_mode(s, p, mode)
    ev = np.empty((8192, ph.N_EV_COLS))
    out = np.empty((0, ph.N_OUT_COLS))
    status, t, n_acc, n_rej, _, n_ev, _, _ = ph.event_integrate(
        s, mode, 0.0, t_end, p, EVENT_RTOL, 1e-10, 1e-3, 0.5, 0.0, 0.0,
        0, out, ev, 0.0, ph.ALL_EVENTS, max_steps, -1)
    return status, t, n_acc + n_rej, ev[:n_ev]


def test_the_horizon_does_not_change_the_integration():
    # the step floor was 1e-14 * t_end: at t_end = 1e11 (1e-3) this run stopped at t = 927.7
    # with "step size underflow"; now the same steps, bit for bit, whatever the horizon
    st1, t1, attempts, ev1 = _kernel_run(1000.0, 10**9)
    assert st1 == ph.DONE and t1 == 1000.0
    st2, t2, attempts2, ev2 = _kernel_run(1e11, attempts)  # the same number of step attempts
    assert st2 == ph.MAX_STEPS and attempts2 == attempts and t2 >= 999.5
    # the two runs differ only in the last step of the first (cut to end on t = 1000)
    a, b = ev1[ev1[:, 1] < 999.5], ev2[ev2[:, 1] < 999.5]
    assert a.shape[0] > 1000 and np.array_equal(a, b)
    apex = a[a[:, 0] == ph.APEX]
    assert apex.shape[0] > 150
    # and simulate() gives the same apexes
    tr = L.simulate(dict(I=0.51), 1000.0, events_only=True)
    assert np.array_equal(tr.apex_heights[tr.apex_times < 999.5], apex[:, 2])


def test_a_long_events_only_run_is_refused_before_it_starts():
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"about 2e\+07 events .* above the limit max_events = "
                                         r"1e\+07 .*raise max_events"):
        L.simulate(None, 1e7, events_only=True)
    with pytest.raises(ValueError, match="above the limit max_events"):
        L.simulate(None, 1e12, events_only=True)
    assert time.perf_counter() - t0 < 0.5
    # a transient keeps nothing before it: the same horizon with most of it dropped passes
    # the check (max_steps=1 then stops the run at once: only the check is tested here)
    with pytest.raises(L.SimulationError, match="max_steps reached"):
        L.simulate(None, 1e7, events_only=True, transient=1e7 - 1e6, max_steps=1)
    with pytest.raises(ValueError, match="max_events must be >= 1"):
        L.simulate(None, 10.0, max_events=0)


def test_a_run_keeping_more_events_than_its_limit_stops_with_the_limit(monkeypatch):
    tr = L.simulate(None, 100.0, events_only=True, max_events=float("inf"))
    n = tr.events.shape[0]
    assert 100 < n < 200  # about 2 per time unit: EVENT_RATE holds here
    with pytest.raises(ValueError, match="about 200 events"):
        L.simulate(None, 100.0, events_only=True, max_events=150)
    # a run with more events than the check before it assumed is still bounded
    monkeypatch.setattr(sys.modules["lce_jump_env.simulate"], "EVENT_RATE", 0.5)
    for method in ("event", "rk4"):
        with pytest.raises(L.SimulationError, match=rf"{method} integration stopped at t = .*: "
                                                    r"1\d\d events kept, above the limit "
                                                    r"max_events = 100"):
            L.simulate(None, 100.0, method=method, dt=1e-3, events_only=True, max_events=100)
    monkeypatch.undo()
    for method in ("event", "rk4"):
        with pytest.raises(ValueError, match="above the limit max_events = 50"):
            L.simulate(None, 100.0, method=method, dt=1e-3, events_only=True, max_events=50)


def test_simulate_cli_refuses_a_run_of_too_many_events(capsys):
    t0 = time.perf_counter()
    assert cli(["simulate", "--t-end", "1e7"]) == 2
    err = capsys.readouterr().err
    assert "above the limit max_events = 1e+07" in err and "--max-events" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert cli(["simulate", "--t-end", "100", "--max-events", "0"]) == 2
    assert "--max-events must be >= 1" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 5.0
    assert cli(["simulate", "--t-end", "100", "--max-events", "50"]) == 2
    assert "above the limit max_events = 50" in capsys.readouterr().err


# ---------------------------------------------------------------- 14: huge sweeps
SWEEP = ["--no-cache", "--no-progress"]
HUGE = [
    (["regime-map", "--x", "I", ".45", ".55", "1000", "--y", "C0", ".35", ".45", "1000", *SWEEP],
     "a --x/--y grid of 1000 x 1000 cells x 1 start(s) is 1e+06 run(s) of 4000 time units"),
    (["bifurcation", "--param", "I", "--start", "0.45", "--stop", "0.55", "--num", "1e9", *SWEEP],
     "--num 1000000000 x --starts 1 is 1e+09 run(s)"),
    (["chaos", "--starts", "1e8", *SWEEP], "--starts 100000000 is 1e+08 run(s)"),
    (["basin", "--y0", "1.2", "4", "1e5", "--r0", "0.8", "1.6", "1e5", *SWEEP],
     "a --y0/--r0 grid of 100000 x 100000 starts is 1e+10 run(s)"),
    (["bifurcation", "--param", "I", "--start", "0.45", "--stop", "0.55", "--num", "3",
      "--t-end", "1e11", "--transient", "0", *SWEEP], "3 run(s) of 1e+11 time units"),
    (["transients", "--num", "1e9", "-o", "figs"], "x --num 1000000000 to --horizon 50000 is"),
    (["transients", "--horizon", "1e11", "-o", "figs"], "to --horizon 1e+11 is 1.37e+03 run(s)"),
    (["reproduce", "--transients", "--horizon", "1e11", "-o", "figs", "--no-cache"],
     "x --num 201 to --horizon 1e+11 is"),
]


@pytest.mark.parametrize("argv, what", HUGE)
def test_huge_sweeps_are_refused_with_their_estimate(argv, what, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    assert cli(argv) == 2
    err = capsys.readouterr().err
    assert what in err, err
    assert "above the limit of 4 GB and 2 h of CPU time" in err and "--no-limit" in err
    assert "a shorter --horizon" in err if "horizon" in what else "a shorter --t-end" in err
    assert " of memory and " in err and " of CPU time (" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert time.perf_counter() - t0 < 5.0  # refused before allocating anything
    assert not list(tmp_path.iterdir())


def test_no_limit_goes_on(capsys, monkeypatch):
    from lce_jump_env.analysis import runs

    # a limit lowered below a small sweep: refused, then run with --no-limit
    monkeypatch.setattr(runs, "MAX_SWEEP_CPU_SECONDS", 1e-6)
    argv = ["bifurcation", "--param", "I", "--start", "0.47", "--stop", "0.5", "--num", "2",
            "--t-end", "60", "--transient", "20", "--no-cache", "--no-progress",
            "--allow-failures"]  # (60 time units are too few to classify)
    assert cli(argv) == 2
    assert "--num 2 x --starts 1 is 2 run(s) of 60 time units" in capsys.readouterr().err
    assert cli(argv + ["--no-limit"]) == 0
    out, err = capsys.readouterr()
    assert "2 value(s) x 1 start(s)" in out and "estimate: --num 2 x --starts 1" in err


def test_the_estimate_bounds_the_measured_memory_and_time():
    from lce_jump_env.analysis import runs, sweeps as sw

    st = sw.SweepSettings(t_end=200.0, transient=100.0, keep=50, stop_converged=False)
    vals = np.linspace(0.45, 0.55, 128)
    sw.bifurcation("I", vals[:2], settings=st, progress=False)  # compiled before measuring
    tracemalloc.start()
    c0 = time.process_time()
    sw.bifurcation("I", vals, settings=st, progress=False)
    cpu = time.process_time() - c0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    est = runs.estimate_sweep(vals.size, 64, st)
    assert peak < est.bytes < 10 * peak, (peak, est.bytes)
    # time: 0.7x the CPU time here (measured); within a factor that a loaded machine keeps
    assert cpu / 20 < est.cpu_seconds < 20 * cpu, (cpu, est.cpu_seconds)
    # the sizes scale as they should, and a request of any size is estimated at once
    big = runs.estimate_sweep(1e12, 1e6, st)
    assert big.bytes > 1e3 * est.bytes and big.over_limit
    with pytest.raises(runs.SweepTooLarge, match="1e\\+12 run"):
        big.check("the request")


def test_counts_accept_exponent_form():
    from lce_jump_env.cli.common import count_arg

    assert count_arg("1e5") == 100000 and count_arg("12") == 12
    with pytest.raises(Exception, match="whole number"):
        count_arg("1.5")
    with pytest.raises(Exception, match="whole number"):
        count_arg("inf")


# ---------------------------------------------------------------- 18: the plot extra
def _no_matplotlib(monkeypatch):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now fails


@pytest.mark.parametrize("argv, option", [
    (["simulate", "--t-end", "50", "--plot", "j.png"], "--plot"),
    (["bifurcation", "--param", "I", "--start", "0.47", "--stop", "0.5", "--num", "2",
      "--t-end", "60", "--transient", "20", "-o", "b.png", "--no-cache", "--no-progress"],
     "-o/--output"),
    (["basin", "--y0", "1.2", "2", "2", "--r0", "1", "1.2", "2", "--t-end", "60", "--transient",
      "20", "-o", "b.png", "--no-cache", "--no-progress"], "-o/--output"),
    (["regime-map", "--x", "I", "0.45", "0.5", "2", "--y", "C0", "0.35", "0.4", "2",
      "--t-end", "60", "--transient", "20", "-o", "r.png", "--no-cache", "--no-progress"],
     "-o/--output"),
    (["reproduce", "--quick", "-o", "figs", "--no-cache"], "lce-jump reproduce"),
    (["transients", "-o", "figs"], "lce-jump transients"),
])
def test_a_missing_plot_extra_is_found_before_computing(argv, option, capsys, tmp_path,
                                                        monkeypatch):
    monkeypatch.chdir(tmp_path)
    _no_matplotlib(monkeypatch)
    import lce_jump_env.analysis.runs as runs

    sim = sys.modules["lce_jump_env.simulate"]  # the module (the package's name is the function)

    def computing(*a, **k):
        raise AssertionError("computed before the check")

    monkeypatch.setattr(sim, "simulate", computing)
    monkeypatch.setattr(runs, "_integrate_rows", computing)
    assert cli(argv) == 2
    err = capsys.readouterr().err
    assert f"{option} writes figures, which need matplotlib: pip install 'lce_jump_env[plot]'" \
        in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not list(tmp_path.iterdir())


# ---------------------------------------------------------------- 19: the license, the build
def _pyproject():
    import tomllib

    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_license_is_an_spdx_string_and_the_build_needs_a_setuptools_that_reads_it():
    d = _pyproject()
    assert d["project"]["license"] == "MIT"  # not the deprecated table {text = "MIT"}
    req = [r for r in d["build-system"]["requires"] if r.startswith("setuptools")]
    assert len(req) == 1
    from packaging.specifiers import SpecifierSet

    spec = SpecifierSet(req[0][len("setuptools"):])
    # SPDX license strings (PEP 639) need setuptools 77; a build with 76 would fail
    assert "77.0" in spec and "76.9" not in spec and "68.0" not in spec


@pytest.mark.slow
def test_the_package_builds_a_wheel_with_the_spdx_license(tmp_path):
    # with the installed setuptools, if it meets the build requirement (no index needed)
    import setuptools
    from packaging.version import Version

    if Version(setuptools.__version__) < Version("77"):
        pytest.skip(f"setuptools {setuptools.__version__} is older than the build needs")
    import shutil

    src = tmp_path / "src"  # a copy: the build's own folders stay out of the checkout
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    shutil.copytree(ROOT / "lce_jump_env", src / "lce_jump_env",
                    ignore=shutil.ignore_patterns("__pycache__"))
    p = subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps",
                        "--no-build-isolation", "-w", str(tmp_path), "-q"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    import zipfile

    (whl,) = tmp_path.glob("lce_jump_env-*.whl")
    with zipfile.ZipFile(whl) as z:
        meta = next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))
        text = z.read(meta).decode()
    assert "License-Expression: MIT" in text
