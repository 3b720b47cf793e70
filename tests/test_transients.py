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


# --------------------------------------------------------------------------------------------
# The survival analysis
# --------------------------------------------------------------------------------------------
from lce_jump_env.analysis.transients import (LongSettings, escape_rate, long_runs, settle_time,  # noqa: E402
                                     survival_curve)


@pytest.mark.nojit
def test_escape_rate_recovers_a_known_rate_from_censored_exponential_lifetimes():
    rng = np.random.default_rng(3)
    kappa = 1.0 / 4000.0
    hits = 0
    for rep in range(40):
        x = rng.exponential(1.0 / kappa, 64)
        fit = escape_rate(x, 5000.0, n_boot=0)  # about 30% censored
        assert fit.n == 64 and fit.n_events == int(np.sum(x <= 5000.0))
        hits += fit.lo <= kappa <= fit.hi
    assert hits >= 34  # a 95% interval covers the true rate in about 38 of 40 repetitions
    big = escape_rate(rng.exponential(1.0 / kappa, 4000), 5000.0, n_boot=200)
    assert abs(big.kappa / kappa - 1) < 0.06 and big.ks_p > 0.01
    assert big.lifetime_interval[0] < 4000.0 < big.lifetime_interval[1]
    # memoryless: the tail after t0 has the same rate
    tail = escape_rate(rng.exponential(1.0 / kappa, 4000), 8000.0, t0=3000.0, n_boot=0)
    assert tail.lo <= kappa <= tail.hi and tail.n < 4000


@pytest.mark.nojit
def test_escape_rate_of_the_open_tent_map_is_ln_of_half_its_slope():
    # x -> 3 min(x, 1 - x) on [0, 1]: the middle third escapes each step, and the fraction of
    # uniform starts still inside after n steps is (2/3)^n exactly: kappa = ln 1.5 per step
    rng = np.random.default_rng(0)
    x = rng.random(20000)
    life = np.zeros(x.size)
    alive = np.ones(x.size, dtype=bool)
    for _ in range(30):
        x = np.where(alive, 3.0 * np.minimum(x, 1.0 - x), x)
        alive &= (x >= 0.0) & (x <= 1.0)
        life += alive
    fit = escape_rate(life, 12.0, dt=1.0, n_boot=200)  # the few alive past 12 are censored
    assert fit.lo <= np.log(1.5) <= fit.hi and abs(fit.kappa - np.log(1.5)) < 0.01
    assert fit.ks_p > 0.01
    np.testing.assert_allclose(survival_curve(life, [0.5, 1.5, 2.5]), (2 / 3) ** np.arange(1, 4),
                               atol=0.01)


@pytest.mark.nojit
def test_escape_rate_flags_a_tail_that_is_not_exponential_and_bounds_persistent_chaos():
    rng = np.random.default_rng(1)
    mix = np.concatenate([rng.exponential(200.0, 250), rng.exponential(3000.0, 250)])
    assert escape_rate(mix, 1500.0, n_boot=300).ks_p < 0.01
    never = escape_rate(np.full(32, np.inf), 50000.0)  # no start settles: only a bound
    assert never.kappa == 0.0 and never.lo == 0.0 and never.lifetime == np.inf
    assert never.hi == pytest.approx(-np.log(0.025) / (32 * 50000.0), rel=1e-6)


@pytest.mark.nojit
def test_settle_time_is_the_start_of_the_first_cycle_every_later_cycle_repeats():
    t = np.arange(40.0)
    yv = np.tile([[1.0, 0.1], [2.0, 0.2]], (20, 1))
    yv[:15] += np.linspace(0.5, 0.01, 15)[:, None]  # a transient, then period 2
    sec = np.column_stack([t, yv])
    ts, bound = settle_time(sec, 2)
    assert ts == 15.0 and not bound  # points 15, 16 are the first cycle every later one repeats
    ts, bound = settle_time(sec[20:], 2)
    assert ts == 20.0 and bound


def test_long_runs_settle_at_i047_and_read_the_regime_at_any_horizon():
    p = L.BalloonParams(I=0.47).as_array()
    S = np.tile(np.array(L.DEFAULT_STATE0), (2, 1))
    S[1, 0] += 3e-9
    st = LongSettings(horizon=6000.0, checkpoints=(3000.0, 6000.0))
    runs = long_runs(np.tile(p, (2, 1)), S, st)
    for r in runs:
        assert r.settled and r.final.kind == "periodic" and r.t_stop <= 6000.0
        assert r.at[6000.0].label == r.final.label
        assert r.kind_at(6000.0, st) == "periodic"
        # the lock is at most one window before the classification first reads periodic
        first = next(t for t in st.horizons if r.kind_at(t, st) == "periodic")
        assert r.settle_time < first
    # the same rows split into other segments give the same runs
    again = long_runs(np.tile(p, (2, 1)), S, LongSettings(horizon=6000.0, seg=750.0,
                                                          checkpoints=(3000.0, 6000.0)))
    for a, b in zip(runs, again):
        assert a.settle_time == b.settle_time and a.final.label == b.final.label


# --------------------------------------------------------------------------------------------
# The command
# --------------------------------------------------------------------------------------------
def test_transients_command_writes_every_example_point_and_the_diagram(tmp_path, capsys):
    import json
    import re

    from lce_jump_env.report.paper import PAPER_EXAMPLES
    from lce_jump_env.cli import main

    out = tmp_path / "figs"
    rc = main(["transients", "--horizon", "6000", "--starts", "2", "--diagrams", "7", "--num", "3",
               "-o", str(out), "--report", str(tmp_path / "t.md"), "--json",
               str(tmp_path / "t.json"), "--no-progress"])
    assert rc == 0
    text = (tmp_path / "t.md").read_text()
    for fig, param, vp, vc, _ in PAPER_EXAMPLES:
        for v in (vp, vc):
            assert f"| {fig} | {param} = {v:g} |" in text
    assert "| 7 | I 0.45-0.5 |" in text and "statements judged at t = 6000" in text
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
        assert (tmp_path / link).is_file()
    assert "/tmp/" not in text and "/work/" not in text
    data = json.loads((tmp_path / "t.json").read_text())
    assert len(data["examples"]) == 24 and len(data["examples"][0]["runs"]) == 2
    assert data["diagrams"]["7"]["kinds"]["6000"][0] in ("periodic", "chaotic")


@pytest.mark.parametrize("argv, msg", [
    (["--diagrams", "8"], "unknown diagram"),
    (["--horizon", "4000"], "--horizon"),
])
def test_transients_command_rejects_bad_settings(argv, msg, capsys):
    from lce_jump_env.cli import main

    assert main(["transients"] + argv) == 2
    assert msg in capsys.readouterr().err


@pytest.mark.slow
def test_reproduce_quick_with_the_long_horizon_stage(tmp_path):
    import json

    from lce_jump_env.cli import main

    out = tmp_path / "figs"
    assert main(["reproduce", "--quick", "--transients", "--horizon", "6000", "-o", str(out),
                 "--report", str(tmp_path / "r.md"), "--no-cache", "--no-progress"]) == 0
    text = (tmp_path / "r.md").read_text()
    assert "## The long horizon: transient chaos (t = 6000)" in text
    assert "Judged at t = 6000 instead" in text and "(--transients)" in text
    data = json.loads((out / "reproduction.json").read_text())
    assert len(data["transients"]["examples"]) == 24
