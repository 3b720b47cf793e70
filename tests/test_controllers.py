"""Classical controllers do what they claim on known cases."""

from __future__ import annotations

import numpy as np
import pytest

from lce_jump_env.control.controllers import (Batch, Constant, DelayedFeedback, OGYController, RandomController,
                                ReturnMap, fit_return_map, rollout)
from agents.lib.metrics import episode_metrics, mean_ci, returns_to_stabilise, wilson_ci


def logistic_runs(controller=None, r=3.9, n=400, seed=0, amp=0.0):
    """The logistic map x' = (r + 0.1 u) x (1 - x): chaotic at r = 3.9, fixed point 1 - 1/r."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.1, 0.9)
    xs, us = [x], []
    u = 0.0
    for _ in range(n):
        if controller is not None:
            u = controller.act(None, {"apex_height": x})[0]
        else:
            u = rng.uniform(-amp, amp)
        us.append(u)
        x = (r + 0.1 * u) * x * (1 - x)
        xs.append(x)
    return np.array(xs), np.array(us)


def test_ogy_stabilises_the_fixed_point_of_the_chaotic_logistic_map():
    H, U = zip(*[logistic_runs(seed=s, amp=1.0) for s in range(20)])
    model = fit_return_map(H, U, m=1, center=0.74, radius=0.02)
    x_star = 1 - 1 / 3.9
    assert model.h_star == pytest.approx(x_star, abs=2e-3)
    assert model.a[0] == pytest.approx(2 - 3.9, abs=0.05)  # f'(x*) = 2 - r
    free, _ = logistic_runs(seed=99, n=400)
    assert np.std(free[-100:]) > 0.1  # chaotic without control
    ctrl = OGYController(model, window=0.02, u_max=1.0)
    xs, us = logistic_runs(ctrl, seed=99, n=1000)
    assert np.std(xs[-100:]) < 1e-9  # period 1 ...
    assert np.max(np.abs(xs[-100:] - x_star)) < 5e-3  # ... at the (fitted) fixed point
    assert np.max(np.abs(us[-50:])) < 0.1  # with small perturbations once on the orbit
    assert ctrl.n_active > 0


def test_ogy_waits_outside_its_window():
    model = ReturnMap(h_star=3.0, a=(-1.5,), g=0.2, g_prev=0.0, resid=0.0, n_points=10)
    c = OGYController(model, window=0.1)
    assert c.control([3.5], 0.0) == 0.0
    assert c.control([3.05], 0.0) == pytest.approx(1.5 * 0.05 / 0.2)
    assert OGYController(model, window=1.0, u_max=0.5).control([3.5], 0.0) == 0.0  # beyond band


def test_delayed_feedback_vanishes_on_a_periodic_sequence_and_acts_off_it():
    c = DelayedFeedback(gain=0.5, period=2)
    acts = [c.act(None, {"apex_height": h})[0] for h in [1.7557, 3.2110] * 10]
    assert np.all(np.array(acts) == 0.0)
    c.reset()
    c.act(None, {"apex_height": 3.0})
    c.act(None, {"apex_height": 2.0})
    a = c.act(None, {"apex_height": 4.0})[0]
    assert a == pytest.approx(0.5 * (3.0 - 4.0))
    assert c.act(None, {})[0] == a  # held until the next apex


def test_delayed_feedback_leaves_the_period2_orbit_of_the_balloon_alone():
    """At I = 0.47 the balloon settles on period-2 jumping (apexes 1.7557 / 3.2110); Pyragas
    feedback with the period-2 delay leaves that orbit alone."""
    kw = {"task": "periodic", "task_kwargs": {"period": 2}, "params": {"I": 0.47}, "warmup": 3000.0}
    ref = rollout("LCEBalloonJump-v0", Batch(lambda: Constant(0.0), 2), 1001, 2, kw, max_steps=200)
    ep = [e for e in ref if e.apex.size > 10 and
          abs(np.sort(e.apex[-2:])[0] - 1.7557) < 0.01][0]
    assert np.sort(ep.apex[-2:]) == pytest.approx([1.7557, 3.2110], abs=0.01)
    fb = rollout("LCEBalloonJump-v0", Batch(lambda: DelayedFeedback(1.0, period=2), 2), 1001, 2,
                 kw, max_steps=200)
    fe = [e for e in fb if e.seed == ep.seed][0]
    assert np.max(np.abs(fe.actions)) < 1e-3
    assert fe.apex == pytest.approx(ep.apex, abs=1e-3)


def test_constant_and_random_controllers():
    c = Constant(0.3)
    assert c.act(None, {})[0] == 0.3
    with pytest.raises(ValueError, match="constant action"):
        Constant(2.0)
    r1, r2 = RandomController(), RandomController()
    r1.reset(5)
    r2.reset(5)
    a, b = [r1.act(None, {}) for _ in range(5)], [r2.act(None, {}) for _ in range(5)]
    assert np.array_equal(a, b) and np.all(np.abs(a) <= 1)
    with pytest.raises(ValueError, match="gain"):
        DelayedFeedback(float("nan"))


def test_constant_action_moves_the_intensity():
    eps = rollout("LCEBalloonJump-v0", Batch(lambda: Constant(-1.0), 1), 3, 1, max_steps=20)
    assert eps[0].actions.shape == (20,) and np.all(eps[0].actions == -1.0)
    assert eps[0].apex.size >= 2


def test_metrics_and_intervals():
    h = [5.0, 2.0, 4.0] + [3.0] * 40
    m = episode_metrics(h, np.zeros(10), period=1, tol=0.05, window=10)
    assert m["success"] == 1.0 and m["returns_to_stabilise"] == 3.0 and m["period"] == 1.0
    assert m["apex_mean"] == pytest.approx(np.mean(h)) and m["control_effort"] == 0.0
    assert np.isnan(returns_to_stabilise(np.array([0.0] * 5 + [1.0]), 0.05, 3))
    p, lo, hi = wilson_ci(18, 20)
    assert p == 0.9 and lo < 0.9 < hi <= 1.0
    mean, lo, hi, n = mean_ci([1.0, 2.0, 3.0, float("nan")])
    assert mean == 2.0 and n == 3 and lo <= 2.0 <= hi


def test_newton_finds_the_stable_period1_orbit_and_the_env_holds_it():
    """At I = 0.49 (action -0.4) one jump to h = 11.52 every 3 beats is a stable orbit."""
    from agents.orbit_search import env_check, newton_orbit

    o = newton_orbit(0.49, (9.5, -1.7), 3)
    assert o is not None and o.is_period1 and o.stable
    assert abs(o.apexes[0] - 11.5223) < 1e-3 and len(o.apexes) == 1
    ok, err = env_check(o)
    assert ok and err < 1e-4


def test_benchmark_case_envs():
    from agents.lib.registry import DEFAULT_CASES, env_of
    from lce_jump_env.control.tasks import task_of, task_targets

    assert task_targets(task_of(*env_of("period2_cycle")))[0] == 2
    assert task_targets(task_of(*env_of("period2")))[0] == 2
    assert task_targets(task_of(*env_of("period1_cycle")))[0] == 1
    assert set(DEFAULT_CASES) >= {"periodic", "period2", "height"}


def test_section_ogy_holds_the_period1_orbit_it_is_built_on():
    """The full-section-map OGY (LQR on (y, ydot, r, phi) at the maxima of r) holds the
    h = 2.505 orbit from its fixed point, and the fixed point is one of the exact map."""
    import gymnasium as gym

    from lce_jump_env.control.controllers import SectionOGY, section_model

    m = section_model()
    assert m.residual < 1e-10
    lam = np.linalg.eigvals(m.A)
    assert np.max(np.abs(lam)) == pytest.approx(2.3416, abs=1e-3)  # unstable at a = 0
    assert np.max(np.abs(np.linalg.eigvals(m.A - m.B @ m.K[None, :]))) < 1
    x = m.x_star
    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=1, vectorization_mode="vector_entry_point")
    for ctrl, held in ((SectionOGY(m, window=1.0), True), (Constant(0.0), False)):
        obs, _ = venv.reset(seed=0, options={"state": [x[0], x[1], x[2], 0.0, x[3]], "warmup": 0.0})
        h = []
        for _ in range(40):
            obs, _, _, _, info = venv.step(np.asarray(ctrl.act(obs[0], {}), np.float32)[None])
            if info.get("_apex_height", [False])[0]:
                h.append(info["apex_height"][0])
        assert bool(info["is_success"][0]) is held
        if held:
            assert np.max(np.abs(np.array(h[-10:]) - 2.505)) < 0.01
    venv.close()


def test_the_height_sum_hardly_separates_the_constants_the_mean_apex_does():
    """Why configs/ppo_height_offset.yaml trains on a mean-apex objective: a = +1 jumps about one
    unit higher than a = 0, but the sum of the heights (the registered reward without the light
    cost) rises by less than 10 %; with offset 5 the episode rewards differ by a factor of five."""
    kw = {"task": "height", "task_kwargs": {"w_light": 0.0}}
    kw5 = {"task": "height", "task_kwargs": {"w_light": 0.0, "offset": 5.0}}
    out = {}
    for a in (0.0, 1.0):
        eps = rollout("LCEBalloonJumpCycle-v0", Batch(lambda a=a: Constant(a), 16), 900, 16, kw)
        eps5 = rollout("LCEBalloonJumpCycle-v0", Batch(lambda a=a: Constant(a), 16), 900, 16, kw5)
        out[a] = (np.mean([e.ret for e in eps]), np.mean([e.apex.mean() for e in eps]),
                  np.mean([e.ret for e in eps5]))
    (s0, h0, o0), (s1, h1, o1) = out[0.0], out[1.0]
    assert h1 - h0 > 0.8
    assert 1.0 < s1 / s0 < 1.1
    assert o0 < 0 and o1 - o0 > 0.5 * abs(o0)


def test_section_model_at_the_apexes_has_the_orbits_floquet_multiplier_and_its_lqr_holds():
    """The apex section of the same h = 2.505 orbit: its fixed point is the apex itself
    (y* = h*), its unstable multiplier is the one of the r-max section (a Floquet multiplier
    does not depend on the section), and the apex LQR holds the orbit the constant loses."""
    import gymnasium as gym

    from lce_jump_env.control.controllers import SectionOGY, section_model

    kw = {"decision": "apex"}
    m = section_model(env_kwargs=kw)
    assert m.residual < 1e-10 and tuple(m.cols) == (0, 2, 3, 4)
    assert m.x_star[0] == pytest.approx(2.505, abs=1e-3)
    lam = np.linalg.eigvals(m.A)
    ref = np.linalg.eigvals(section_model().A)
    assert np.max(np.abs(lam)) == pytest.approx(np.max(np.abs(ref)), rel=1e-5)
    assert np.max(np.abs(np.linalg.eigvals(m.A - m.B @ m.K[None, :]))) < 1
    s0 = np.zeros(5)
    s0[list(m.cols)] = m.x_star
    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=1, vectorization_mode="vector_entry_point",
                        **kw)
    for ctrl, held in ((SectionOGY(m, window=1.0), True), (Constant(0.0), False)):
        obs, _ = venv.reset(seed=0, options={"state": s0.tolist(), "warmup": 0.0})
        h = []
        for _ in range(40):
            obs, _, _, _, info = venv.step(np.asarray(ctrl.act(obs[0], {}), np.float32)[None])
            h.append(info["apex_height"][0])
        assert bool(info["is_success"][0]) is held
        if held:
            assert np.max(np.abs(np.array(h[-10:]) - m.x_star[0])) < 1e-3
    venv.close()
    with pytest.raises(ValueError, match="decision"):
        section_model("LCEBalloonJump-v0")


def test_the_apex_lqr_holds_more_starts_than_the_r_max_lqr_on_the_same_seeds():
    """The graded step hold (starts within 1e-3 of the h = 2.505 orbit), 60 seeds paired: the
    LQR of the apex section loses none that the LQR of the r-max section holds, and holds more
    (the benchmark's 200 seeds: 98 % against 92 %, McNemar 11:0)."""
    from lce_jump_env.control.controllers import SectionOGY, section_model
    from agents.lib.episodes import run_episodes
    from lce_jump_env.control.policies import ControllerPolicy

    seeds = list(range(20000, 20060))
    m_r, m_a = section_model(), section_model(env_kwargs={"decision": "apex"})
    pr = ControllerPolicy("r", "LCEBalloonJumpHold-v0", {}, lambda: SectionOGY(m_r, window=1.0))
    pa = ControllerPolicy("a", "LCEBalloonJumpHold-v0", {"decision": "apex"},
                          lambda: SectionOGY(m_a, window=1.0))
    sr = np.array([bool(o.success) for o in run_episodes(pr, seeds)])
    sa = np.array([bool(o.success) for o in run_episodes(pa, seeds)])
    assert not np.any(sr & ~sa)
    assert sa.mean() >= 0.95 and sa.sum() > sr.sum()


def test_section_model_refuses_a_start_it_cannot_simulate():
    """Newton from a wild start (rdot = 1000 at an apex) steps to states the integrator cannot
    follow; a failed row keeps its state, which Newton would take for a fixed point (it did,
    with residual 0): it is refused by name instead. A non-physical start is refused by the env."""
    from lce_jump_env.control.controllers import section_model

    with pytest.raises(ValueError, match="could not be simulated"):
        section_model(env_kwargs={"decision": "apex"}, x0=[3.0, 1.4, 1e3, 0.2])
    with pytest.raises(ValueError, match="radius r must be > 0"):
        section_model(env_kwargs={"decision": "apex"}, x0=[-2.95, -2.38, -0.57, 0.44])
