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
