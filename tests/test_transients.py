"""Exact resumes of the event integrator, the long-horizon ensembles and the survival analysis."""

import numpy as np
import pytest

import lce_jump_env as L
from lce_jump_env import physics as ph

H_MAX = 0.5


def _run(p, stops, t_end, resumable=True, ev_size=4000):
    """One run from the default start, called once per entry of ``stops`` and once to t_end
    (and again on every full event buffer); returns (state, mode, t, h, events, memory)."""
    s = np.array(L.DEFAULT_STATE0)
    m = np.zeros(2, np.int64)
    ph.initial_mode(s, p, m)
    mem = ph.fresh_memory()
    t, h = 0.0, 1e-3
    ev = np.empty((ev_size, ph.N_EV_COLS))
    chunks = []
    for te in list(stops) + [t_end]:
        while True:
            if resumable:
                res = ph.event_integrate_resumable(s, m, mem, t, te, p, 1e-10, 1e-10, h, H_MAX,
                                                   0.0, 0.0, 0, np.empty((0, 7)), ev, 0.0,
                                                   ph.ALL_EVENTS, 1 << 40, -1)
            else:
                res = ph.event_integrate(s, m, t, te, p, 1e-10, 1e-10, h, H_MAX, 0.0, 0.0, 0,
                                         np.empty((0, 7)), ev, 0.0, ph.ALL_EVENTS, 1 << 40, -1)
            st, t, h, n_ev = res[0], res[1], res[6], res[5]
            chunks.append(ev[:n_ev].copy())
            if st == ph.DONE:
                break
            assert st == ph.EV_FULL, ph.STATUS_NAMES[st]
    return s, m, t, h, np.concatenate(chunks), mem


def test_a_chaotic_run_split_into_calls_equals_the_uninterrupted_run_bit_for_bit():
    # I = 0.51 is chaotic (lambda ~ +0.12): any difference of one step would grow to O(1)
    # within a few hundred time units, so equality at t = 1500 means the same steps throughout.
    p = L.BalloonParams(I=0.51).as_array()
    one = _run(p, [], 1500.0)
    for split in ([0.7, 137.3, 500.0, 1000.0, 1234.5678], [750.0]):
        part = _run(p, split, 1500.0)
        np.testing.assert_array_equal(part[0], one[0])  # state
        np.testing.assert_array_equal(part[1], one[1])  # lit, contact
        assert part[2] == one[2] and part[3] == one[3]  # time and step proposal
        np.testing.assert_array_equal(part[4], one[4])  # every event
        np.testing.assert_array_equal(part[5], one[5])  # the step memory
    # the size of the event buffer (how often a call stops for room) changes nothing either
    small = _run(p, [], 1500.0, ev_size=40)
    np.testing.assert_array_equal(small[4], one[4])
    np.testing.assert_array_equal(small[0], one[0])
    # ... whereas the per-call integrator split at the same points drifts apart: the test above
    # would see a missing piece of memory
    legacy_one = _run(p, [], 1500.0, resumable=False)
    legacy_split = _run(p, [0.7, 137.3, 500.0, 1000.0, 1234.5678], 1500.0, resumable=False)
    assert np.max(np.abs(legacy_one[0][:2] - legacy_split[0][:2])) > 1e-3


def test_resumable_run_stops_at_the_first_step_end_past_t_end():
    p = L.BalloonParams(I=0.51).as_array()
    s, m, t, h, ev, mem = _run(p, [], 200.0)
    assert 200.0 <= t < 200.0 + H_MAX
    assert mem[ph.MEM_VALID] == 1.0
    # the per-call integrator ends exactly on t_end, and both agree closely before chaos grows
    s2, _, t2, _, ev2, _ = _run(p, [], 200.0, resumable=False)
    assert t2 == 200.0
    n = min(ev.shape[0], ev2.shape[0]) // 4
    np.testing.assert_allclose(ev[:n, 1], ev2[:n, 1], atol=1e-6)


def test_batch_resumable_equals_serial_resumable_runs():
    n = 4
    P = np.tile(L.BalloonParams(I=0.51).as_array(), (n, 1))
    P[:, ph.I_] = np.linspace(0.47, 0.53, n)
    S = np.tile(np.array(L.DEFAULT_STATE0), (n, 1))
    M = ph.initial_modes(S, P)
    MEM = ph.fresh_memory(n)
    T = np.zeros(n)
    H = np.full(n, 1e-3)
    EV = np.empty((n, 1000, 7))
    N = np.zeros(n, dtype=np.int64)
    ST = np.zeros(n, dtype=np.int64)
    ph.batch_integrate_resumable(S, M, MEM, T, np.full(n, 300.0), H, P, 1e-10, 1e-10, H_MAX, EV,
                                 N, ST, np.zeros(n), ph.ALL_EVENTS, 1 << 40)
    assert np.all(ST == ph.DONE)
    for k in range(n):
        s, m, t, h, ev, mem = _run(P[k], [], 300.0)
        np.testing.assert_array_equal(S[k], s)
        np.testing.assert_array_equal(EV[k, :N[k]], ev)
        np.testing.assert_array_equal(MEM[k], mem)
        assert T[k] == t and H[k] == h
