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
