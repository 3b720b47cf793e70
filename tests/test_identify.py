"""Identification of a plant off the model (lce_jump_env.control.identify, .adaptive): the parameter
sensitivities of the apex section map agree across step sizes and predict a beat of a plant
with a known offset; the least-squares identification recovers the offsets of plants drawn by
the env's own param_jitter (up to the model's exact symmetry) and, what matters, their own
period-1 orbit; the fixed point of the nominal parameters is the section model's."""

import numpy as np
import pytest

import lce_jump_env  # noqa: F401
from lce_jump_env.control import adaptive as A
from lce_jump_env.control import identify as I
from lce_jump_env.params import PARAM_NAMES

APEX = {"decision": "apex", "param_jitter": 0.02}
#: the combination of the parameters that the section map does not see (an exact symmetry of
#: the model: V_L, P_ext, n1 and alpha scaled together)
SYMMETRY = np.array([1.0 if n in ("V_L", "P_ext", "n1", "alpha") else 0.0 for n in PARAM_NAMES]) / 2


@pytest.fixture(scope="module")
def chaos():
    """40 beats of the chaos of three plants drawn at +-2 % (seeds 50000..), as a controller
    sees them, and the hold env's settings, template and start."""
    rec = I.record_beats("LCEBalloonJumpCycle-v0", 50000, 3, 40, APEX)
    settings, tpl, x0 = A.hold_template()
    return rec, settings, tpl, x0


def _rows(rec, n=8):
    """``n`` beats of the record (spread over its plants)."""
    idx = np.linspace(0, len(rec.actions) - 1, n).astype(int)
    return {k: v[idx] for k, v in rec.snap.items()}, rec.actions[idx]


def test_the_jacobians_agree_across_two_step_sizes(chaos):
    rec, settings, _, _ = chaos
    snap, U = _rows(rec)
    nom = settings.plant.params.as_array()
    s1 = I.sensitivities(settings, snap, U, nom)
    s2 = I.sensitivities(settings, snap, U, nom, eps_x=4e-6, eps_a=4e-4, eps_theta=4e-4)
    assert s1.ok.all() and s2.ok.all()
    np.testing.assert_array_equal(s1.f, s2.f)
    for a, b in ((s1.Jtheta, s2.Jtheta), (s1.Ja, s2.Ja), (s1.Jx, s2.Jx)):
        a, b = a.reshape(len(U), -1), b.reshape(len(U), -1)
        rel = np.abs(a - b).max(1) / np.abs(b).max(1)
        assert np.median(rel) < 1e-3, rel
    # the successor itself is the beat of the snapshot
    Xn, ok = I.beat(settings, snap, U)
    np.testing.assert_array_equal(Xn, s1.f)


def test_j_theta_predicts_the_beat_of_a_plant_with_a_known_small_offset(chaos):
    rec, settings, _, _ = chaos
    snap, U = _rows(rec, 12)
    nom = settings.plant.params.as_array()
    sens = I.sensitivities(settings, snap, U, nom)
    rng = np.random.default_rng(1)
    th = 1e-3 * rng.uniform(-1, 1, (len(U), len(PARAM_NAMES)))
    Xt, ok = I.beat(settings, snap, U, nom * (1 + th))
    e_lin = np.abs(sens.predict(dtheta=th) - Xt).max(1)
    e_nom = np.abs(sens.f - Xt).max(1)
    good = ok & sens.ok & (e_nom > 1e-6)
    assert good.sum() >= 10
    assert np.median(e_lin[good] / e_nom[good]) < 0.05


def test_identification_recovers_the_offsets_and_the_plants_own_orbit(chaos):
    rec, settings, tpl, x0 = chaos
    nom = settings.plant.params.as_array()
    true = rec.true_params / nom - 1
    assert np.abs(true).max() <= 0.02 and np.abs(true).max() > 0.01  # the env's own draw
    ids = I.identify(settings, rec, 0.02)
    th = np.array([i.theta for i in ids])
    for g, idn in enumerate(ids):
        assert idn.rms_fit < 1e-4 * idn.rms_nominal and idn.rms_nominal > 1e-2
        # the one direction the data cannot fix is the model's symmetry
        assert idn.n_identified == len(PARAM_NAMES) - 1
        assert abs(idn.directions[-1] @ SYMMETRY) > 0.99
        # every other parameter, and the ratios the model depends on, are recovered
        p_id, p_true = nom * (1 + th[g]), rec.true_params[g]
        def ratio(p):
            return np.concatenate([np.delete(p, np.flatnonzero(SYMMETRY)),
                                   p[SYMMETRY > 0][1:] / p[SYMMETRY > 0][0]])
        np.testing.assert_allclose(ratio(p_id), ratio(p_true), rtol=1e-6)
    # scaling V_L, P_ext, n1 and alpha together leaves the beat unchanged
    snap, U = _rows(rec, 4)
    a, _ = I.beat(settings, snap, U, rec.true_params[0])
    b, _ = I.beat(settings, snap, U, rec.true_params[0] * (1 + 0.02 * (SYMMETRY > 0)))
    assert np.abs(a - b).max() < 1e-8
    # the identified plant's orbit is the true plant's; the nominal orbit is far from it
    fp_true = I.fixed_point(settings, tpl, rec.true_params, x0)
    fp_id = I.fixed_point(settings, tpl, nom * (1 + th), x0)
    fp_nom = I.fixed_point(settings, tpl, nom, x0)
    assert (fp_true.residual < 1e-10).all() and (fp_id.residual < 1e-10).all()
    assert I.scaled_distance(fp_id.x, fp_true.x, settings).max() < 3e-4
    assert I.scaled_distance(fp_nom.x, fp_true.x, settings).min() > 1e-2


def test_plants_at_5_percent_are_identified_to_their_own_orbit(chaos):
    _, settings, tpl, x0 = chaos
    rec = I.record_beats("LCEBalloonJumpCycle-v0", 50000, 2, 30, {**APEX, "param_jitter": 0.05})
    nom = settings.plant.params.as_array()
    assert np.abs(rec.true_params / nom - 1).max() > 0.03
    ids = I.identify(settings, rec, 0.05)
    fp_true = I.fixed_point(settings, tpl, rec.true_params, x0)
    fp_id = I.fixed_point(settings, tpl, nom * (1 + np.array([i.theta for i in ids])), x0)
    assert I.scaled_distance(fp_id.x, fp_true.x, settings).max() < 1e-6
    fp_nom = I.fixed_point(settings, tpl, nom, x0)
    assert I.scaled_distance(fp_true.x, fp_nom.x, settings).min() > 2e-2


def test_the_fixed_point_of_the_nominal_parameters_is_the_section_models():
    from lce_jump_env.control.section import section_model

    settings, tpl, x0 = A.hold_template()
    fp = I.fixed_point(settings, tpl, settings.plant.params.as_array(), x0 + 1e-3)
    mdl = section_model("LCEBalloonJumpCycle-v0", env_kwargs={"decision": "apex"})
    np.testing.assert_allclose(fp.x[0], mdl.x_star, rtol=0, atol=1e-9)
    assert abs(fp.x[0, 0] - 2.505) < 1e-3
    np.testing.assert_allclose(fp.A[0], mdl.A, rtol=0, atol=1e-3 * np.abs(mdl.A).max())
    np.testing.assert_allclose(fp.B[0], mdl.B[:, 0], rtol=0, atol=1e-3 * np.abs(mdl.B).max())
    mult = np.linalg.eigvals(fp.A[0])
    assert np.abs(mult).max() > 2.0  # the orbit is unstable


def test_sensor_noise_is_weighted_through_the_beat_and_the_orbit_still_found(chaos):
    _, settings, tpl, x0 = chaos
    rec = I.record_beats("LCEBalloonJumpCycle-v0", 50000, 3, 30, {**APEX, "obs_noise": 1e-4})
    assert rec.noise == 1e-4
    ids = I.identify(settings, rec, 0.02)
    nom = settings.plant.params.as_array()
    fp_true = I.fixed_point(settings, tpl, rec.true_params, x0)
    fp_id = I.fixed_point(settings, tpl, nom * (1 + np.array([i.theta for i in ids])), x0)
    assert I.scaled_distance(fp_id.x, fp_true.x, settings).max() < 3e-3
    # the fit leaves the noise (about 1e-4 observation scales, stretched by the beat)
    assert all(1e-5 < i.rms_fit < 3e-3 < i.rms_nominal for i in ids)


def test_the_online_identifier_finds_the_orbit_from_a_few_beats():
    import gymnasium as gym

    from lce_jump_env.plant import plant_of

    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=3,
                        vectorization_mode="vector_entry_point", **APEX)
    try:
        venv.reset(seed=50000)
        plant = plant_of(venv, "test")
        ident = A.OnlineIdentifier(plant.config, 0.02, schedule=(2, 4, 6))
        ident.reset(3)
        np.testing.assert_array_equal(ident.x[1], ident.nominal.x[0])
        for _ in range(7):
            ident.observe(I.sensed_snapshot(plant))
            ident.record(np.zeros(3))
            venv.step(np.zeros((3, 1), np.float32))
        assert [h[0] for h in ident.history] == [2, 4, 6] and ident.identified.all()
        settings, tpl, x0 = A.hold_template()
        fp_true = I.fixed_point(settings, tpl, plant.PB.copy(), x0)
        assert I.scaled_distance(ident.x, fp_true.x, settings).max() < 3e-3
    finally:
        venv.close()


def test_the_refining_integrator_walks_a_reference_off_by_eps_to_the_plants_orbit():
    import gymnasium as gym

    n, eps = 4, 2e-3
    out = {}
    for refine in (0.0, 0.3):
        venv = gym.make_vec("LCEBalloonJumpHold-v0", num_envs=n,
                            vectorization_mode="vector_entry_point", decision="apex")
        try:
            obs, _ = venv.reset(seed=50000)
            ctrl = A.AdaptiveHold(0.02, schedule=(), refine=refine)  # the nominal plant
            ctrl.attach(venv)
            ctrl.reset(list(range(n)))
            x_true = ctrl.x_ref.copy()
            w = I._weights(ctrl.config)
            d = np.random.default_rng(0).standard_normal((n, 4)) * w
            ctrl.x_ref += eps * d / np.linalg.norm(d / w, axis=1, keepdims=True)
            acts = []
            for _ in range(60):
                a = ctrl.act_batch(obs)
                acts.append(a[:, 0])
                obs, _, _, _, info = venv.step(a.astype(np.float32))
            out[refine] = (np.abs(np.array(acts[-10:])).mean(0),
                           I.scaled_distance(ctrl.x_ref, x_true, ctrl.config), info)
        finally:
            venv.close()
    a0, d0, info0 = out[0.0]
    a1, d1, info1 = out[0.3]
    assert info0["is_success"].all() and info1["is_success"].all()  # both hold a period 1
    # held off by eps, the loop settles on a neighbouring orbit with a steady action ...
    assert (a0 > 10 * eps).all() and np.allclose(d0, eps)
    # ... which the integrator walks to the plant's own orbit (steady action about 0)
    assert (d1 < 1e-4).all() and (a1 < 0.05 * a0).all()


@pytest.mark.slow
def test_the_adaptive_fvi_reaches_the_plants_own_orbit_where_the_nominal_fvi_cannot():
    from lce_jump_env.control.controllers import rollout

    kw = {"decision": "apex", "param_jitter": 0.02}
    # two plants of the +-2 % chaos (seeds 50004, 50005) on which the nominal fvi fails
    nominal = rollout("LCEBalloonJumpCycle-v0", A.make_planner("fvi_lqr", 0.02), 50004, 2, kw)
    ctrl = A.make_planner("adaptive_fvi", 0.02)
    adaptive = rollout("LCEBalloonJumpCycle-v0", ctrl, 50004, 2, kw)
    assert not any(e.success for e in nominal)
    assert all(e.success for e in adaptive)
    # it holds the plant's own orbit with (almost) no action: the identified orbit is exact
    assert all(np.abs(e.actions[-10:]).max() < 1e-3 for e in adaptive)
    settings, tpl, x0 = A.hold_template()
    fp = I.fixed_point(settings, tpl, ctrl.plant.PB.copy(), x0)
    assert I.scaled_distance(ctrl.ident.x, fp.x, settings).max() < 1e-6
