"""Analysis layer: periods, regimes, the 0-1 test, Lyapunov exponents and the energy balance."""

import math

import numpy as np
import pytest

import lce_jump_env as L
from lce_jump_env import analysis as an


def logistic_orbit(r, n, x0=0.3, transient=1000):
    x = x0
    for _ in range(transient):
        x = r * x * (1 - x)
    out = np.empty(n)
    for i in range(n):
        x = r * x * (1 - x)
        out[i] = x
    return out


# ---------------------------------------------------------------------------------------------
# period detection
# ---------------------------------------------------------------------------------------------
@pytest.mark.nojit
@pytest.mark.parametrize("k", [1, 2, 4, 7])
def test_detect_period_exact(k):
    base = np.random.default_rng(k).uniform(1, 3, k)
    seq = np.concatenate([np.random.default_rng(99).uniform(0, 5, 37), np.tile(base, 40)])
    assert an.detect_period(seq) == k
    rows = np.column_stack([seq, 2 * seq])
    assert an.detect_period_rows(rows) == k


@pytest.mark.nojit
def test_detect_period_noise_and_tolerance():
    rng = np.random.default_rng(3)
    base = np.tile([1.0, 2.5, 1.7], 60)
    small = base + 1e-9 * rng.standard_normal(base.size)
    big = base + 1e-3 * rng.standard_normal(base.size)
    assert an.detect_period(small) == 3
    assert an.detect_period(big) is None
    assert an.detect_period(big, rtol=1e-2, atol=1e-2) == 3


@pytest.mark.nojit
def test_detect_period_non_periodic_and_short():
    assert an.detect_period(logistic_orbit(4.0, 500)) is None
    assert an.detect_period(np.random.default_rng(0).random(300)) is None
    assert an.detect_period([1.0, 2.0, 1.0]) is None  # too short to decide
    # a period longer than max_period is not reported
    seq = np.tile(np.random.default_rng(1).random(40), 10)
    assert an.detect_period(seq, max_period=32) is None
    assert an.detect_period(seq, max_period=40) == 40
    with pytest.raises(ValueError):
        an.detect_period([1.0, np.nan] * 20)


# ---------------------------------------------------------------------------------------------
# regime classification on synthetic sections
# ---------------------------------------------------------------------------------------------
def synthetic_run(period_beats, jumps_per_cycle, n_cycles=80, beat=3.4, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(1, 3, (period_beats, 2))
    heights = rng.uniform(1.5, 6, jumps_per_cycle)
    sec, ap = [], []
    for c in range(n_cycles):
        for b in range(period_beats):
            t = (c * period_beats + b) * beat
            y, yd = pts[b] + noise * rng.standard_normal(2)
            sec.append([t, y, yd, 1.3, 0.0, 0.2])
        for j in range(jumps_per_cycle):
            ap.append([(c * period_beats + 0.5 + j * period_beats / jumps_per_cycle) * beat,
                       heights[j]])
    return np.array(sec), np.array(ap), heights


@pytest.mark.nojit
def test_classify_periodic():
    sec, ap, heights = synthetic_run(4, 2)
    reg = an.classify(sec, ap, n_switches=sec.shape[0])
    assert reg.kind == "periodic" and reg.period == 4 and reg.jumps == 2
    assert reg.distinct_heights == 2
    assert sorted(reg.apex_heights) == pytest.approx(sorted(heights))
    assert reg.cycle_time == pytest.approx(4 * 3.4)
    assert reg.label == "P4 (2 jumps)"


@pytest.mark.nojit
def test_classify_chaotic_rest_failed():
    sec, ap, _ = synthetic_run(3, 3, noise=0.1)
    reg = an.classify(sec, ap, n_switches=100)
    assert reg.kind == "chaotic" and reg.period == 0
    assert reg.jumps == pytest.approx(1.0, abs=0.05)
    assert an.classify(sec, ap, n_switches=0).kind == "rest"
    assert an.classify(sec[:10], ap[:10], n_switches=10).kind == "failed"
    from lce_jump_env import physics as ph

    assert an.classify(sec, ap, n_switches=5, status=ph.NONFINITE).kind == "failed"
    assert an.classify(sec, ap, n_switches=0, status=ph.MAX_STEPS).kind == "rest"


@pytest.mark.nojit
def test_same_attractor():
    s1, a1, _ = synthetic_run(2, 2, seed=1)
    s2, a2, _ = synthetic_run(2, 2, seed=2)
    r1 = an.classify(s1, a1, 100)
    r1b = an.classify(s1[1:], a1, 100)  # the same orbit seen one beat later
    r2 = an.classify(s2, a2, 100)
    assert an.same_attractor(r1, r1b)
    assert not an.same_attractor(r1, r2)
    assert an.same_attractor(an.Regime("chaotic"), an.Regime("chaotic"))
    assert not an.same_attractor(an.Regime("chaotic"), an.Regime("rest"))


def test_classify_trajectory_at_i047(orbit47, p47):
    tr = L.simulate(p47, 400.0, state0=orbit47.state, events_only=True, transient=100.0)
    reg = an.classify_trajectory(tr)
    assert reg.kind == "periodic"
    assert reg.cycle_time == pytest.approx(orbit47.cycle_time, rel=1e-6)
    assert sorted(reg.apex_heights) == pytest.approx(sorted(orbit47.apex_heights), abs=1e-6)
    sec = an.poincare_section(tr, "r_max", 100.0)
    assert np.all(sec[:, 0] >= 100.0) and np.allclose(sec[:, 4], 0.0)
    on = an.poincare_section(tr, "contact_on")
    assert np.allclose(on[:, 1], on[:, 3], atol=1e-9)  # y = r at an impact
    assert an.apex_sequence(tr, 100.0).size == tr.apex_heights[tr.apex_times >= 100.0].size


# ---------------------------------------------------------------------------------------------
# the 0-1 test
# ---------------------------------------------------------------------------------------------
@pytest.mark.nojit
@pytest.mark.parametrize("k", [1, 2, 3, 5])
def test_zero_one_periodic_is_near_zero(k):
    base = np.random.default_rng(k).uniform(1, 3, k)
    assert abs(an.zero_one_test(np.tile(base, 2000 // k + 1)[:2000])) < 0.15


@pytest.mark.nojit
def test_zero_one_logistic_is_near_one():
    assert an.zero_one_test(logistic_orbit(4.0, 2000)) > 0.9
    assert abs(an.zero_one_test(logistic_orbit(3.5, 2000))) < 0.15  # period 4
    with pytest.raises(ValueError):
        an.zero_one_test(np.arange(10.0))


# ---------------------------------------------------------------------------------------------
# Lyapunov exponents
# ---------------------------------------------------------------------------------------------
@pytest.mark.nojit
def test_lyapunov_map_logistic_ln2():
    res = an.lyapunov_map(lambda x: 4.0 * x * (1.0 - x), 0.3, 100_000)
    assert res.exponent == pytest.approx(math.log(2.0), abs=0.01)
    assert res.stderr < 0.01


@pytest.mark.nojit
def test_lyapunov_map_stable_period_two():
    r = 3.2
    s = math.sqrt((r + 1) * (r - 3))
    x1, x2 = (r + 1 + s) / (2 * r), (r + 1 - s) / (2 * r)
    exact = 0.5 * math.log(abs(r * (1 - 2 * x1) * r * (1 - 2 * x2)))
    res = an.lyapunov_map(lambda x: r * x * (1.0 - x), 0.3, 5000)
    assert exact < 0
    assert res.exponent == pytest.approx(exact, abs=1e-6)


def test_conditional_lyapunov_stable_orbit_and_chaos(orbit47):
    res = an.conditional_lyapunov_batch(
        [L.BalloonParams(I=0.47), L.BalloonParams(I=0.51)], [orbit47.state, None],
        t_end=1500.0, transient=300.0)
    stable, chaos = res
    assert stable.exponent < 0 and stable.exponent + 3 * stable.stderr < 0
    assert chaos.exponent > 0.05 and chaos.exponent - 3 * chaos.stderr > 0
    assert stable.n_renorm > 1000
    with pytest.raises(ValueError):
        an.conditional_lyapunov(L.BalloonParams(), t_end=10.0, transient=20.0)


# ---------------------------------------------------------------------------------------------
# energy
# ---------------------------------------------------------------------------------------------
@pytest.mark.nojit
def test_hertz_force_values():
    assert an.hertz_force(1.2, 1.0, 1e4) == 0.0
    d = 0.01
    assert an.hertz_force(1.0 - d, 1.0, 1e4) == pytest.approx(4 / 3 * 1e4 * d ** 1.5)


def test_energy_balances_on_periodic_orbit(orbit47, p47):
    reg, wb = an.cycle_work(p47, orbit47.state, t_settle=200.0, t_record=200.0)
    assert reg.kind == "periodic"
    assert wb.hertz_work > 0 and wb.damping_work > 0
    assert wb.hertz_work == pytest.approx(wb.damping_work, rel=1e-5)
    assert abs(wb.delta_energy) < 1e-6 and abs(wb.residual) < 1e-6
    assert wb.n_contacts == reg.jumps
    assert wb.hertz_compression < 0 < wb.hertz_restitution


def test_window_work_matches_energy_change(p47):
    wb = an.work_balance(p47, (300.0, 314.0))
    assert abs(wb.residual) < 1e-6 * max(1.0, wb.damping_work)
    assert wb.hertz_work - wb.damping_work == pytest.approx(wb.delta_energy, abs=1e-6)
    # free flight high above the substrate: no contact work, damping drains the energy
    fl = an.work_balance(p47, (0.0, 1.0), state0=(50.0, 0.0, 1.0, 0.0, 0.0))
    assert fl.hertz_work == 0.0 and fl.n_contacts == 0
    assert fl.damping_work == pytest.approx(-fl.delta_energy, rel=1e-6)
    with pytest.raises(ValueError):
        an.work_balance(p47, (10.0, 5.0))


def test_orbit_window_work_spans_cycle_balance(orbit47, p47):
    ww = an.orbit_window_work(p47, orbit47.state, orbit47.cycle_time, orbit47.cycle_time)
    # a window of exactly one cycle balances wherever it starts
    assert np.allclose(ww["hertz"], ww["damping"], rtol=1e-4)
    assert ww["start"].max() < orbit47.cycle_time


def test_conditional_lyapunov_independent_of_d0_and_chunk():
    P = [L.BalloonParams(I=0.51), L.BalloonParams(V_L=0.7)]
    kw = dict(t_end=2500.0, transient=500.0)
    a = an.conditional_lyapunov_batch(P, d0=1e-6, **kw)
    b = an.conditional_lyapunov_batch(P, d0=1e-8, tau=3.0, **kw)
    for x, y in zip(a, b):
        assert abs(x.exponent - y.exponent) < 3 * (x.stderr + y.stderr) + 1e-3
    assert a[0].regime.kind == "chaotic" and a[1].regime.kind == "periodic"
