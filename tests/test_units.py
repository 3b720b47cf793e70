"""The separately compiled kernels (``physics._Unit``): found, compiled once, called by address.

The event integrator (``_event_core``) and its boundary layers (``_sigma_phase``) are compiled on
their own, for one signature, and their callers call them through a pointer instead of compiling
their code once more (issue 28, the cold start). The results are pinned bit for bit elsewhere
(tests/test_pinned_outputs.py); these tests check the mechanism.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numba.core import errors

from lce_jump_env import physics as ph

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"),
                                reason="the compiled kernels")


def _integrate(s: np.ndarray, p: np.ndarray) -> tuple:
    mode = np.zeros(2, dtype=np.int64)
    ph.initial_mode(s, p, mode)
    ev = np.zeros((64, ph.N_EV_COLS))
    out = np.zeros((0, ph.N_OUT_COLS))
    res = ph.event_integrate(s, mode, 0.0, 5.0, p, 1e-9, 1e-9, 1e-3, 0.05, 0.0, 0.0, 0, out, ev,
                             -np.inf, ph.ALL_EVENTS, 100_000, -1)
    return res, ev[:res[5]].copy()


def test_the_kernels_that_reach_a_unit_know_it():
    assert ph._event_core._units() == (ph._SIGMA_PHASE,)
    assert ph._sigma_phase._units() == ()
    for kernel in (ph.event_integrate, ph.event_integrate_resumable, ph._advance, ph._run_one,
                   ph.serial_run_blocks, ph.batch_run_blocks, ph.batch_integrate,
                   ph.lyapunov_pairs):
        assert ph._EVENT_CORE in kernel._units(), kernel.py_func.__name__
    assert ph.hertz_force._units() == () and ph.rk4_integrate._units() == ()


def test_a_unit_is_compiled_once_for_callers_with_arrays_of_any_layout():
    from lce_jump_env.params import DEFAULT_STATE0, BalloonParams

    p = BalloonParams().as_array()
    s = np.array(DEFAULT_STATE0, dtype=np.float64)
    res_c, ev_c = _integrate(s.copy(), p.copy())
    # the same run from strided views (layout A): the same compiled unit, the same bits
    S = np.zeros((5, 3))
    S[:, 1] = s
    P = np.zeros((11, 2))
    P[:, 0] = p
    res_a, ev_a = _integrate(S[:, 1], P[:, 0])
    assert res_c == res_a and ev_c.tobytes() == ev_a.tobytes()
    assert res_c[0] == ph.DONE and res_c[5] > 0
    assert ph._event_core.signatures == [ph._EVENT_CORE.argtypes]
    assert ph._sigma_phase.signatures == [ph._SIGMA_PHASE.argtypes]
    assert ph._EVENT_CORE._slot.value and ph._SIGMA_PHASE._slot.value


def test_a_call_with_the_wrong_arguments_is_a_typing_error():
    import numba

    @numba.njit
    def bad(x):
        return ph._event_core_call(x, x)

    with pytest.raises(errors.TypingError, match="_event_core takes 21 arguments, got 2"):
        bad(np.zeros(3))


@pytest.mark.slow
def test_a_caller_loaded_from_the_cache_finds_its_unit(tmp_path):
    """A fresh process that loads ``event_integrate`` from a warm cache sets the unit's pointer
    before the call (the cold process compiled both): the same output."""
    code = ("import numpy as np, lce_jump_env.physics as ph\n"
            "from lce_jump_env.params import DEFAULT_STATE0, BalloonParams\n"
            "s = np.array(DEFAULT_STATE0); p = BalloonParams().as_array()\n"
            "m = np.zeros(2, dtype=np.int64); ph.initial_mode(s, p, m)\n"
            "ev = np.zeros((64, 7)); out = np.zeros((0, 7))\n"
            "r = ph.event_integrate(s, m, 0.0, 5.0, p, 1e-9, 1e-9, 1e-3, 0.05, 0.0, 0.0, 0, out,"
            " ev, -np.inf, ph.ALL_EVENTS, 100000, -1)\n"
            "print(r, s.tobytes().hex(), ph.event_integrate.stats.cache_hits)\n")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [os.environ.get("PYTHONPATH")] if p])
    runs = [subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True,
                           text=True, timeout=600, check=True) for _ in range(2)]
    cold, warm = (r.stdout.rsplit(" Counter", 1) for r in runs)
    assert cold[0] == warm[0]
    assert "({" not in cold[1] and "): 1" in warm[1]  # compiled, then loaded from the cache
