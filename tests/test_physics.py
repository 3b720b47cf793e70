"""Kernel tests: the right-hand side, the closed forms, and the integrators' convergence."""

import math

import numpy as np
import pytest

import lce_jump_env as L
from lce_jump_env import physics as ph
from lce_jump_env.params import dark_equilibrium_radius
from lce_jump_env.simulate import H_MAX


def numpy_rhs(state, p, lit):
    """Eqs. 15, 16 and the phi equation written out plainly from the paper, for reference."""
    y, ydot, r, rdot, phi = state
    d = r - y
    F = (4.0 / 3.0) * p.E * np.sqrt(r) * d**1.5 if y <= r else 0.0
    yddot = -p.g - p.beta * ydot + F
    eps_L = -p.C0 * phi
    rddot = (p.n1 / (p.rho_L * p.V_L * r) - p.P_ext * r**2 / (p.rho_L * p.V_L)
             - 2 * (r - 1 - eps_L) / (r * p.rho_L * (1 + eps_L))
             - p.alpha * r**2 / (p.rho_L * p.V_L) * rdot)
    phidot = p.I * (1 - phi) - phi if lit else -phi
    return np.array([ydot, yddot, rdot, rddot, phidot])


@pytest.mark.nojit
def test_rhs_matches_numpy_reference():
    rng = np.random.default_rng(1)
    out = np.empty(5)
    for _ in range(200):
        p = L.BalloonParams(C0=rng.uniform(0, 0.9), V_L=rng.uniform(0.3, 2), P_ext=rng.uniform(0, 1),
                            beta=rng.uniform(0, 0.3), n1=rng.uniform(0.1, 2), rho_L=rng.uniform(0.2, 3),
                            alpha=rng.uniform(0, 0.5), E=rng.uniform(1e3, 5e4), g=rng.uniform(0.1, 2),
                            R_p=rng.uniform(0.6, 1.5), I=rng.uniform(0, 1))
        s = np.array([rng.uniform(0.5, 2.0), rng.normal(), rng.uniform(0.6, 1.6), rng.normal(),
                      rng.uniform(0, 0.9)])
        for lit in (False, True):
            ph.rhs5(0.0, s, p.as_array(), lit, out)
            np.testing.assert_allclose(out, numpy_rhs(s, p, lit), rtol=1e-13, atol=1e-13)


@pytest.mark.nojit
def test_phi_closed_forms_eqs_17_to_19():
    I = 0.47
    t = np.linspace(0, 5, 11)
    # Eq. 17: lit from phi = 0
    eq17 = I / (I + 1) * (1 - np.exp(-t * (I + 1)))
    np.testing.assert_allclose([ph.phi_exact(x, 0.0, True, I) for x in t], eq17, rtol=1e-14, atol=1e-15)
    # Eq. 18: lit from phi_dark
    phid = 0.1
    eq18 = I / (I + 1) + (phid - I / (I + 1)) * np.exp(-t * (I + 1))
    np.testing.assert_allclose([ph.phi_exact(x, phid, True, I) for x in t], eq18, rtol=1e-14)
    # Eq. 19: dark from phi_illum
    np.testing.assert_allclose([ph.phi_exact(x, 0.3, False, I) for x in t], 0.3 * np.exp(-t), rtol=1e-14)
    # and each solves its ODE (central difference)
    for lit, phi_a in ((True, 0.05), (False, 0.3)):
        for x in (0.3, 1.7):
            e = 1e-5
            d = (ph.phi_exact(x + e, phi_a, lit, I) - ph.phi_exact(x - e, phi_a, lit, I)) / (2 * e)
            assert d == pytest.approx(ph.phi_rate(ph.phi_exact(x, phi_a, lit, I), lit, I), rel=1e-8)


@pytest.mark.nojit
def test_event_trajectory_phi_is_the_closed_form_on_every_light_piece():
    p = L.BalloonParams(I=0.51)
    tr = L.simulate(p, 12.0, dt_out=0.05)
    switches = np.concatenate([[0.0], tr.switch_times, [np.inf]])
    ev = tr.events
    for a, b in zip(switches[:-1], switches[1:]):
        m = (tr.t > a) & (tr.t < b)
        if not m.any():
            continue
        lit = tr.lit[m][0]
        assert np.all(tr.lit[m] == lit)
        if a == 0.0:
            phi_a = tr.state0[4]
        else:
            phi_a = ev[(ev[:, 1] == a) & (ev[:, 0] >= ph.LIGHT_ON), 6][0]
        expect = [ph.phi_exact(t - a, phi_a, lit, p.I) for t in tr.t[m]]
        np.testing.assert_allclose(tr.phi[m], expect, rtol=1e-12, atol=1e-14)


@pytest.mark.nojit
def test_rk4_phi_follows_the_closed_form_step_by_step():
    p = L.BalloonParams(I=0.51)
    h = 1e-3
    tr = L.simulate(p, 4.0, method="rk4", dt=h, dt_out=None)
    phi = np.concatenate([[tr.state0[4]], tr.phi])
    r = np.concatenate([[tr.state0[2]], tr.r])
    lit = r[:-1] > p.R_p  # the paper's rule: the light state at the start of each step
    expect = np.array([ph.phi_exact(h, a, l, p.I) for a, l in zip(phi[:-1], lit)])
    np.testing.assert_allclose(phi[1:], expect, rtol=0, atol=1e-14)
    assert lit.any() and not lit.all()


@pytest.mark.nojit
def test_free_flight_and_apex_closed_forms():
    g, beta = 0.8, 0.05
    y0, v0 = 1.3, 2.0
    # RK4 with a tiny step on y'' = -g - beta y'
    y, v, h = y0, v0, 1e-4
    f = lambda v: -g - beta * v  # noqa: E731
    for _ in range(20000):  # t = 2
        k1y, k1v = v, f(v)
        k2y, k2v = v + 0.5 * h * k1v, f(v + 0.5 * h * k1v)
        k3y, k3v = v + 0.5 * h * k2v, f(v + 0.5 * h * k2v)
        k4y, k4v = v + h * k3v, f(v + h * k3v)
        y += h / 6 * (k1y + 2 * k2y + 2 * k3y + k4y)
        v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    yy, vv = ph.free_flight(2.0, y0, v0, g, beta)
    assert yy == pytest.approx(y, abs=1e-12) and vv == pytest.approx(v, abs=1e-12)
    tau, ya = ph.flight_apex(y0, v0, g, beta)
    assert ph.free_flight(tau, y0, v0, g, beta)[1] == pytest.approx(0.0, abs=1e-14)
    assert ya == pytest.approx(ph.free_flight(tau, y0, v0, g, beta)[0], rel=1e-14)
    # no damping and tiny velocities: the series branch matches the ballistic formulas
    tau0, ya0 = ph.flight_apex(0.0, 1e-3, g, 1e-6)
    assert tau0 == pytest.approx(1e-3 / g, rel=1e-9) and ya0 == pytest.approx(1e-6 / (2 * g), rel=1e-8)


@pytest.mark.nojit
def test_dense_output_coefficients_reproduce_the_step():
    # at x = 1 the dense output must give the step's end; at x = 0 its start
    z = np.array([1.5, 0.3, 1.1, -0.2])
    K = np.random.default_rng(0).normal(size=(16, 4))
    F = np.empty((7, 4))
    znew = z + 0.1 * (ph._DB @ K[:12])
    dz = znew - z
    F[0] = dz
    F[1] = 0.1 * K[0] - dz
    F[2] = 2 * dz - 0.1 * (K[12] + K[0])
    F[3:] = 0.1 * (ph._DD @ K)
    for i in range(4):
        assert ph._dense(z, F, i, 0.0) == z[i]
        assert ph._dense(z, F, i, 1.0) == pytest.approx(znew[i], abs=1e-15)
    assert np.sum(ph._DB) == pytest.approx(1.0, abs=1e-14)


def test_rk4_blind_switch_is_first_order_and_located_switch_is_higher(p47, ref50):
    def err(h, loc):
        tr = L.simulate(p47, 50.0, method="rk4", dt=h, locate_switch=loc, events_only=True)
        return np.max(np.abs(tr.final_state - ref50))

    hs = (4e-4, 2e-4, 1e-4)
    blind = np.array([err(h, False) for h in hs])
    located = np.array([err(h, True) for h in hs])
    # the paper's method: errors shrink only about linearly (ratio ~2 per halving)
    assert np.all(blind[:-1] / blind[1:] < 3.5)
    assert 1e-3 < blind[-1] < 1e-2  # ~4e-3 at the paper's h = 1e-4
    # with the switch located, the order rises (the contact onset stays non-smooth: ~2.5-3.5)
    assert np.all(located[:-1] / located[1:] > 4.0)
    assert located[-1] < blind[-1] / 100


def test_event_error_shrinks_with_tolerance(p47):
    ref = L.simulate(p47, 20.0, events_only=True, rtol=1e-13, atol=1e-13).final_state
    errs = [np.max(np.abs(L.simulate(p47, 20.0, events_only=True, rtol=t, atol=t).final_state - ref))
            for t in (1e-8, 1e-10, 1e-12)]
    assert all(a > 10 * b for a, b in zip(errs[:-1], errs[1:])), errs
    assert errs[-1] < 1e-9


def test_event_default_within_1e5_at_t50_and_agrees_with_small_step_rk4(p47, ref50):
    ev = L.simulate(p47, 50.0, events_only=True).final_state
    assert np.max(np.abs(ev - ref50)) < 1e-5
    rk = L.simulate(p47, 50.0, method="rk4", dt=2.5e-5, locate_switch=True, events_only=True).final_state
    assert np.max(np.abs(rk - ref50)) < 1e-6


def test_periodic_orbit_apex_heights_and_cycle(p47, orbit47):
    o = orbit47
    assert o.period == 2
    t_end = 30 * o.cycle_time
    ref = L.simulate(p47, t_end, state0=o.state, events_only=True, rtol=1e-13, atol=1e-13)
    ev = L.simulate(p47, t_end, state0=o.state, events_only=True)
    rk = L.simulate(p47, t_end, state0=o.state, method="rk4", events_only=True)
    n = min(ref.apex_heights.size, ev.apex_heights.size, rk.apex_heights.size)
    assert n >= 58
    err_ev = np.max(np.abs(ev.apex_heights[:n] - ref.apex_heights[:n]))
    err_rk = np.max(np.abs(rk.apex_heights[:n] - ref.apex_heights[:n]))
    assert err_ev < 1e-7
    assert err_rk > 100 * err_ev
    # the orbit is periodic: heights and times repeat every `period` apexes
    h, t = ref.apex_heights, ref.apex_times
    np.testing.assert_allclose(h[2:], h[:-2], atol=1e-9)
    np.testing.assert_allclose(t[2:] - t[:-2], o.cycle_time, atol=1e-8)
    # the cycle spans a whole number of beating cycles (two here)
    beat = np.diff(ref.rmax_times[-5:]).mean()
    assert o.cycle_time / beat == pytest.approx(round(o.cycle_time / beat), abs=1e-6)


def test_invariants_on_a_long_chaotic_run():
    tr = L.simulate(L.BalloonParams(I=0.51), 2000.0, dt_out=0.05)
    assert np.all(tr.phi >= 0) and np.all(tr.phi < 1)
    assert np.all(tr.r > 0)
    assert np.all(np.isfinite(tr.y))
    ev = tr.events
    assert np.all(np.diff(ev[:, 1]) >= 0)  # events in time order
    # lit flag agrees with r > R_p away from the switches
    far = np.abs(tr.r - tr.params.R_p) > 1e-6
    assert np.array_equal(tr.lit[far], tr.r[far] > tr.params.R_p)
    # mode events alternate
    for on, off in ((ph.CONTACT_ON, ph.CONTACT_OFF), (ph.LIGHT_ON, ph.LIGHT_OFF)):
        k = ev[(ev[:, 0] == on) | (ev[:, 0] == off), 0]
        assert np.all(k[1:] != k[:-1])
    # at every contact event the gap is zero, at every switch r = R_p
    c = ev[(ev[:, 0] == ph.CONTACT_ON) | (ev[:, 0] == ph.CONTACT_OFF)]
    assert np.max(np.abs(c[:, 2] - c[:, 4])) < 1e-9
    s = ev[(ev[:, 0] == ph.LIGHT_ON) | (ev[:, 0] == ph.LIGHT_OFF)]
    assert np.max(np.abs(s[:, 4] - tr.params.R_p)) < 1e-9
    # apexes are in flight, at ydot = 0, and higher than the samples around them
    a = tr.event_states("apex")
    assert np.all(a[:, 1] > a[:, 3])
    assert tr.y.max() <= tr.apex_heights.max() + 1e-9


def test_resting_at_the_dark_equilibrium_stays_at_rest():
    p = L.BalloonParams(I=0.47)
    r_eq = dark_equilibrium_radius(p)
    d_s = (3 * p.g / (4 * p.E * math.sqrt(r_eq))) ** (2 / 3)  # static Hertz indentation
    tr = L.simulate(p, 300.0, state0=(r_eq - d_s, 0.0, r_eq, 0.0, 0.0), dt_out=0.5)
    assert tr.light_on_times.size == 0 and tr.apex_heights.size == 0
    assert tr.rmax_times.size == 0  # no beating, so no beating maxima (rounding noise ignored)
    assert np.max(np.abs(tr.r - r_eq)) < 1e-9
    assert np.max(np.abs(tr.y - (r_eq - d_s))) < 1e-7  # integrator noise on a stiff, lightly damped rest


def test_default_start_self_oscillates_and_jumps(p47):
    tr = L.simulate(p47, 300.0, dt_out=0.05)
    assert tr.r.max() > p47.R_p and tr.light_on_times.size > 50
    assert tr.apex_heights.size > 50 and np.median(tr.apex_heights[10:] - tr.event_states("apex")[10:, 3]) > 0.3
    beat = np.diff(tr.rmax_times[-20:])
    assert np.std(beat) < 1e-6 and 3.0 < beat.mean() < 3.8  # settled on the beating limit cycle


def test_comes_to_rest_on_the_substrate_without_hanging():
    # n1 = 0.57: the bounces decay through ever shorter micro-bounces into sustained contact
    tr = L.simulate(L.BalloonParams(n1=0.57), 1000.0, events_only=True)
    assert tr.final_mode[1] == 1  # in contact at the end
    on, off = tr.contact_onsets, tr.contact_ends
    assert on.size == off.size + 1 and np.all(off > on[:-1]) and np.all(on[1:] > off)
    assert on[-1] < 500.0  # it settled
    assert abs(tr.final_state[1]) < 1e-4
    # steps stay bounded: sustained contact costs about as much as a contact oscillation needs
    assert tr.n_steps + tr.n_rejected < 200 * 1000
    # the micro-bounces before rest get short, without chattering into zero-length flights
    flights = on[1:] - off
    assert flights[-1] < 0.05 * flights[0] and np.all(flights > 0)


def test_chunked_runs_agree_with_one_run(monkeypatch, p47):
    import sys

    S = sys.modules["lce_jump_env.simulate"]  # the module (the package exports the function)
    one = L.simulate(p47, 30.0, dt_out=0.01)
    monkeypatch.setattr(S, "_BLOCK", 37)  # force many buffer-full restarts
    many = L.simulate(p47, 30.0, dt_out=0.01)
    np.testing.assert_array_equal(one.t, many.t)
    np.testing.assert_allclose(many.y, one.y, atol=1e-8)
    np.testing.assert_allclose(many.apex_heights, one.apex_heights, atol=1e-8)


def test_batch_integrate_equals_serial_runs(p47):
    n = 6
    S = np.tile(np.array(L.DEFAULT_STATE0), (n, 1))
    S[:, 0] += np.linspace(0, 1e-3, n)
    P = np.tile(p47.as_array(), (n, 1))
    P[:, ph.I_] = np.linspace(0.45, 0.55, n)
    M = ph.initial_modes(S, P)
    EV = np.empty((n, 400, 7))
    N = np.zeros(n, dtype=np.int64)
    ST = np.zeros(n, dtype=np.int64)
    S0 = S.copy()
    ph.batch_integrate(S, M, np.zeros(n), np.full(n, 40.0), np.full(n, 1e-3), P, 1e-10, 1e-10,
                       H_MAX, EV, N, ST, np.zeros(n), ph.ALL_EVENTS, 1 << 40, -1)
    assert np.all(ST == ph.DONE)
    for k in range(n):
        tr = L.simulate(L.BalloonParams(*P[k]), 40.0, state0=S0[k], events_only=True)
        np.testing.assert_array_equal(tr.final_state, S[k])
        np.testing.assert_array_equal(tr.events, EV[k, :N[k]])


def test_micro_bounces_and_grazing_take_offs_on_a_resting_balloon():
    # A balloon at rest in the dark (r constant) and the centre dropped from 0.3 d_s above
    # contact: the contact oscillation leaves the substrate in ever shorter, ever shallower
    # flights (take-offs and onsets that approach grazing), then the balloon rests.
    p = L.BalloonParams(I=0.47)
    r_eq = dark_equilibrium_radius(p)
    d_s = (3 * p.g / (4 * p.E * math.sqrt(r_eq))) ** (2 / 3)
    runs = [L.simulate(p, 60.0, state0=(r_eq + 0.3 * d_s, 0.0, r_eq, 0.0, 0.0), events_only=True,
                       rtol=tol, atol=tol) for tol in (1e-8, 1e-10, 1e-12)]
    counts = {tr.contact_onsets.size for tr in runs}
    assert len(counts) == 1 and counts.pop() > 20  # the same bounces at every tolerance
    np.testing.assert_allclose(runs[1].contact_onsets, runs[2].contact_onsets, atol=1e-7)
    np.testing.assert_allclose(runs[1].contact_ends, runs[2].contact_ends, atol=1e-7)
    tr = runs[1]
    flights = tr.contact_onsets[1:] - tr.contact_ends
    assert np.all(flights > 0) and flights[-1] < 0.2 * flights[0]
    assert tr.final_mode[1] == 1 and tr.apex_heights.max() < r_eq + 0.3 * d_s
    assert tr.light_on_times.size == 0


def test_stop_at_each_beating_maximum_advances_one_cycle_per_call():
    p = L.BalloonParams(I=0.51).as_array()
    s = np.array(L.DEFAULT_STATE0)
    m = np.zeros(2, np.int64)
    ph.initial_mode(s, p, m)
    ev = np.empty((64, 7))
    t, h, stops = 0.0, 1e-3, []
    for _ in range(20):
        st, t, _, _, _, n_ev, h, _ = ph.event_integrate(
            s, m, t, t + 100.0, p, 1e-10, 1e-10, h, H_MAX, 0.0, 0.0, 0, np.empty((0, 7)), ev, 0.0,
            1 << ph.R_MAX, 1 << 40, ph.R_MAX)
        assert st == ph.STOPPED and n_ev == 1 and abs(ev[0, 1] - t) < 1e-12  # recorded once, there
        stops.append(t)
    assert np.diff(stops).min() > 3.0  # never re-stops at the maximum it started from
    one = L.simulate(L.BalloonParams(I=0.51), stops[-1] + 1.0, events_only=True)
    np.testing.assert_allclose(one.rmax_times[:20], stops, atol=1e-8)


@pytest.mark.parametrize("lit", [False, True])
@pytest.mark.parametrize("mode", ["time", "time_contact", "sigma"])
def test_unrolled_dop853_gives_the_bits_of_the_generic_loops(mode, lit):
    """The hot path (``_dop853_step_t/_s``, ``_dop853_dense_t/_s``, written out from the
    tableau) reproduces the generic loops ``_dop853_step``/``_dop853_dense`` bit for bit."""
    rng = np.random.default_rng(0)
    p = L.BalloonParams(I=0.51).as_array()
    sig = mode == "sigma"
    contact = mode != "time"
    n = 5 if sig else 4
    for _ in range(200):
        z = np.array([rng.uniform(0.5, 2.0), rng.normal(), rng.uniform(0.9, 1.6), rng.normal(),
                      rng.uniform(0.0, 0.5)])
        if sig:
            z[1] = z[3] - abs(rng.normal()) - 0.1  # d' > 0: a contact onset
        t = rng.uniform(-5, 50)
        t_a = t - rng.uniform(0, 3)
        x = rng.uniform(0, 0.3) if sig else t
        phi_a = rng.uniform(0, 0.4)
        h = 10.0 ** rng.uniform(-6, -0.5)
        tol = 10.0 ** rng.uniform(-12, -6)
        out = []
        for unrolled in (False, True):
            K = np.zeros((16, 5))
            zn = np.zeros(5)
            F = np.zeros((7, 5))
            ph._f4(x, z, p, t_a, phi_a, lit, contact, sig, t, K, 0)
            if unrolled and sig:
                err = ph._dop853_step_s(x, z, h, p, t_a, phi_a, lit, t, K, zn, tol, tol)
                ph._dop853_dense_s(x, z, h, zn, p, t_a, phi_a, lit, t, K, F)
            elif unrolled:
                err = ph._dop853_step_t(x, z, h, p, t_a, phi_a, lit, contact, K, zn, tol, tol)
                ph._dop853_dense_t(x, z, h, zn, p, t_a, phi_a, lit, contact, K, F)
            else:
                tmp = np.zeros(5)
                err = ph._dop853_step(x, z, h, p, t_a, phi_a, lit, contact, sig, t, n, K, tmp,
                                      zn, tol, tol)
                ph._dop853_dense(x, z, h, zn, p, t_a, phi_a, lit, contact, sig, t, n, K, tmp, F)
            out.append((np.float64(err).tobytes(), K[:, :n].tobytes(), zn[:n].tobytes(),
                        F[:, :n].tobytes()))
        assert out[0] == out[1]
