"""The adaptive table policy (lce_jump_env.control.tableadapt, agents.adapt_table): the stored
parameter sensitivities are those of identify.sensitivities; the identification through the
chaos table places the orbit of plants drawn with known parameters far closer than the nominal
model does; the orbit table reproduces its own samples; the shipped policy loads by name,
refuses another env, and acts the same in a batch of any size."""

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env
from lce_jump_env.control import adaptive as A
from lce_jump_env.control import identify as I
from lce_jump_env.control.policies import MODELS, AdaptiveTablePolicy
from lce_jump_env.control.tableadapt import (
    IdentTable,
    OrbitTable,
    chaos_record,
    row_sensitivities,
)
from lce_jump_env.plant import plant_of

NAME = "table_adaptive_period1_apex"
FOLDER = MODELS / NAME


@pytest.fixture(scope="module")
def policy():
    return lce_jump_env.load_policy(NAME)


@pytest.fixture(scope="module")
def template():
    return A.hold_template("apex")


def test_it_loads_by_name_as_the_adaptive_table(policy):
    assert isinstance(policy, AdaptiveTablePolicy)
    assert policy.env_id == "LCEBalloonJumpApex-v0" and policy.env_kwargs == {}
    assert not policy.needs_simulator
    assert policy.jtheta.shape == (len(policy.table), policy.table.n_candidates, 4, 11)


def test_the_stored_j_theta_is_that_of_identify_sensitivities(policy, template):
    """Three rows of the beat table, three candidates each: the float16 J_theta of the folder
    against sensitivities afresh on the same states (and the template reproduces the rows'
    stored successors)."""
    config, tpl, _ = template
    rows, cands = np.array([0, 2500, 6000]), np.array([0, 10, 20])
    c = np.linspace(-1, 1, policy.table.n_candidates).astype(np.float32).astype(np.float64)
    X = np.repeat(policy.table.X[rows], cands.size, 0)
    s = row_sensitivities(config, tpl, X, np.tile(c[cands], rows.size), jx=False)
    assert s["ok"].all()
    np.testing.assert_allclose(s["F"], policy.table.F[rows][:, cands].reshape(-1, 4),
                               atol=1e-5)
    stored = policy.jtheta[rows][:, cands].reshape(-1, 4, 11)
    scale = np.abs(s["Jt"]).max(axis=(1, 2), keepdims=True)
    assert np.abs(stored - s["Jt"]).max() / scale.max() < 2e-3  # float16 storage


def test_identification_through_the_table_places_the_orbits_of_known_plants(policy, template):
    """Four plants drawn at +-2 % (selection seeds 50000..: their true parameters known to
    the test), 30 beats of their chaos under a = 0 as the policy sees them: the identified
    orbit (the orbit table at the identified offsets) is within 2e-2 (scaled) of the plant's
    own (Newton on the true parameters) for every plant, and closer than the nominal orbit."""
    config, tpl, x0 = template
    n = 4
    venv = gym.make_vec("LCEBalloonJumpApex-v0", num_envs=n,
                        vectorization_mode="vector_entry_point", param_jitter=0.02)
    ctrl = policy.batch(n)
    try:
        obs, _ = venv.reset(seed=50000)
        true = plant_of(venv, "test").PB.copy()
        ctrl.reset(list(range(n)))
        xs = [ctrl.section_state(obs)]
        for _ in range(30):
            obs, *_ = venv.step(np.zeros((n, 1), np.float32))
            xs.append(ctrl.section_state(obs))
    finally:
        venv.close()
    H = np.stack(xs)
    th = np.array([policy.ident.identify(H[:-1, g], H[1:, g], 0.05) for g in range(n)])
    x_id, _, _ = policy.orbits.orbit(th)
    fp = I.fixed_point(config, tpl, true, x0)
    nom = I.fixed_point(config, tpl, config.plant.params.as_array(), x0).x[0]
    assert (fp.residual < 1e-9).all()
    d_id = I.scaled_distance(x_id, fp.x, config)
    d_nom = I.scaled_distance(nom[None], fp.x, config)
    assert (d_id < 2e-2).all() and (d_id < d_nom).all(), (d_id, d_nom)


def test_the_orbit_table_reproduces_its_samples_and_the_model(policy, template):
    config, tpl, x0 = template
    o = policy.orbits
    i = np.array([0, len(o) // 2, len(o) - 1])
    x, Am, B = o.orbit(o.theta[i])
    np.testing.assert_array_equal(x, o.x[i])
    np.testing.assert_array_equal(Am, o.A[i])
    nom = I.fixed_point(config, tpl, config.plant.params.as_array(), x0)
    x0_, _, _ = o.orbit(np.zeros(11))
    assert I.scaled_distance(x0_, nom.x, config)[0] < 1e-9


def test_the_tables_refuse_arrays_that_do_not_fit():
    with pytest.raises(ValueError, match="IdentTable: X"):
        IdentTable(np.zeros((3, 4)), np.zeros((3, 4)), np.zeros((3, 4, 4)), np.zeros((3, 4, 10)),
                   np.ones(3, bool))
    with pytest.raises(ValueError, match="OrbitTable"):
        OrbitTable(np.zeros((2, 11)), np.zeros((2, 4)), np.zeros((2, 4, 4)), np.zeros((2, 3)),
                   np.zeros((2, 4, 11)))


def test_it_refuses_another_env(policy):
    env = gym.make("LCEBalloonJumpCycle-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\(table_adaptive_period1_apex\) was made for gym.make"
                                         r".*decision: made for 'apex', this env has 'cycle'"):
        policy.reset(seed=0, env=env)


def test_a_row_acts_the_same_in_a_batch_of_any_size(policy):
    """Three envs of +-2 % plants for 45 decisions (past the identification at 30 and into the
    lookahead): each row's actions, fed the same observations alone, are the same bits."""
    n, steps = 3, 45
    venv = gym.make_vec(policy.env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        param_jitter=0.02)
    ctrl = policy.batch(n)
    try:
        obs, _ = venv.reset(seed=50010)
        ctrl.reset(list(range(n)))
        O, U = [], []
        for _ in range(steps):
            a = ctrl.act_batch(obs)
            O.append(obs.copy())
            U.append(a.copy())
            obs, *_ = venv.step(a.astype(np.float32))
    finally:
        venv.close()
    O, U = np.stack(O), np.stack(U)
    assert np.abs(U[policy.settings["id_beats"]:]).max() > 0  # it acted after identifying
    for i in range(n):
        one = policy.batch(1)
        one.reset([0])
        alone = np.stack([one.act_batch(O[k, i:i + 1]) for k in range(steps)])
        np.testing.assert_array_equal(alone[:, 0], U[:, i])


def test_its_folder_says_how_it_was_built():
    import json

    m = json.loads((FOLDER / "model.json").read_text())
    meta = json.loads((FOLDER / "meta.json").read_text())
    assert m["kind"] == "table" and set(m["adaptive"]) >= {"jitter", "id_beats", "depth"}
    assert meta["algo"] == "adapt_table" and meta["status"] == "finished"
    assert meta["commands"][0].startswith("python -m agents.adapt_table")


def test_the_build_runs_end_to_end_on_a_tiny_budget(tmp_path):
    """agents.adapt_table on a base table of 3 rows, 2 plants x 3 beats of chaos and 3 orbit
    samples: every step's file, a folder that loads as the adaptive policy and acts, and a
    rerun that finds the build finished."""
    import shutil

    from agents import adapt_table
    from lce_jump_env.control.beattable import BeatTable

    base = tmp_path / "table_p"
    base.mkdir()
    src = MODELS / "table_period1_apex"
    for f in ("model.json", "best_value.pt", "meta.json", "config.json"):
        shutil.copy2(src / f, base / f)
    t = BeatTable.load(src / "table.npz")
    BeatTable(t.X[:3], t.F[:3], t.J[:3], t.ok[:3], t.scale).save(base / "table.npz")
    cfg = adapt_table.AdaptConfig(base=str(base), ident_jitters=(0.02,), ident_envs=(2,),
                                  ident_beats=3, orbit_samples=3, id_beats=2)
    out = tmp_path / "run"
    meta = adapt_table.build(cfg, out, command="python -m agents.adapt_table (test)")
    assert meta["status"] == "finished" and all((out / f).is_file() for f in adapt_table.STEPS)
    assert meta["steps"]["ident.npz"]["rows"] == 6
    again = adapt_table.build(cfg, out, command="again")
    assert again["steps"] == meta["steps"]
    with pytest.raises(ValueError, match="built with other settings"):
        adapt_table.build(adapt_table.AdaptConfig(base=str(base), orbit_samples=4), out)
    # the policy's own settings change without recomputing the tables
    cfg2 = adapt_table.AdaptConfig(base=str(base), ident_jitters=(0.02,), ident_envs=(2,),
                                   ident_beats=3, orbit_samples=3, id_beats=2,
                                   nominal_rms=0.015, nominal_noise=1e-4)
    again = adapt_table.build(cfg2, out, command="policy settings")
    assert again["steps"] == meta["steps"]
    dest = adapt_table.export(out, tmp_path / "table_adaptive_p")
    pol = lce_jump_env.load_policy(dest)
    assert isinstance(pol, AdaptiveTablePolicy) and len(pol.table) == 3
    assert pol.settings["nominal_rms"] == 0.015 and pol.settings["nominal_noise"] == 1e-4
    env = gym.make(pol.env_id, param_jitter=0.02)
    obs, info = env.reset(seed=3)
    pol.reset(seed=3, env=env)
    for _ in range(4):  # the nominal light, the identification, the lookahead
        a = pol.act(obs, info)
        obs, *_ = env.step(a.astype(np.float32))
    assert env.action_space.contains(a.astype(np.float32))


def test_the_build_refuses_bad_settings():
    from agents.adapt_table import AdaptConfig

    with pytest.raises(ValueError, match="same length"):
        AdaptConfig(ident_jitters=(0.02, 0.05), ident_envs=(4,))
    with pytest.raises(ValueError, match="depth must be 1 or 2"):
        AdaptConfig(depth=3)
    with pytest.raises(ValueError, match="unknown AdaptConfig keys"):
        AdaptConfig.from_dict({"jiter": 0.02})


def _beats(jitter, noise, seed, n, beats, policy):
    """The section states the policy sees over ``beats`` beats of the chaos (a = 0) of ``n``
    plants (seeds ``seed ..``), (beats + 1, n, 4)."""
    return chaos_record(policy, n, seed, beats, param_jitter=jitter, obs_noise=noise)[0]


def test_the_nominal_residual_tells_sensor_noise_from_a_plant_off_the_model(policy):
    """Four nominal plants seen through sensor noise 1e-3 and four plants +-2 % off the model
    (noise-free; selection seeds 50000..), 20 beats of chaos: the nominal model's median
    one-beat error is below the shipped gate for every nominal plant and above it for every
    plant off the model (selection seeds 50000..50063: 4e-3 - 1.2e-2 against 1.2e-2 - 0.54)."""
    gate = policy.settings["nominal_rms"]
    assert gate > 0
    nom = _beats(0.0, 1e-3, 50000, 4, 20, policy)
    off = _beats(0.02, 0.0, 50000, 4, 20, policy)
    rn = [policy.ident.nominal_residual(nom[:-1, g], nom[1:, g]) for g in range(4)]
    ro = [policy.ident.nominal_residual(off[:-1, g], off[1:, g]) for g in range(4)]
    assert max(rn) < gate < min(ro), (rn, ro)
    assert policy.ident.nominal_residual(np.full((3, 4), np.nan), np.zeros((3, 4))) == np.inf


def test_past_the_gate_a_nominal_plant_gets_the_nominal_table_policys_actions(policy):
    """Nominal plants seen through sensor noise 1e-3 (the gate passes them): from the decision
    of the identification on, the adaptive policy's actions are those of the nominal table
    policy (TableLookahead with its filter, started at that decision) fed the same
    observations; before it, the nominal light."""
    from lce_jump_env.control.beattable import TableLookahead

    n, steps, k0 = 3, 40, policy.settings["id_beats"]
    venv = gym.make_vec(policy.env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        obs_noise=1e-3)
    ctrl = policy.batch(n)
    try:
        obs, _ = venv.reset(seed=50003)
        ctrl.reset(list(range(n)))
        O, U = [], []
        for _ in range(steps):
            a = ctrl.act_batch(obs)
            O.append(obs.copy())
            U.append(a[:, 0].copy())
            obs, *_ = venv.step(a.astype(np.float32))
    finally:
        venv.close()
    assert ctrl.nominal.all() and not ctrl.theta.any()
    U = np.stack(U)
    assert not U[:k0].any()
    base = TableLookahead(policy.table, policy._fvi, policy.settings["hold_q"],
                          policy.settings["nominal_noise"])
    base.reset(list(range(n)))
    ref = np.stack([base.act_batch(O[k])[:, 0] for k in range(k0, steps)])
    np.testing.assert_array_equal(U[k0:], ref.astype(np.float32).astype(np.float64))
    assert np.abs(U[k0:]).max() > 0


def test_the_gate_refuses_bad_settings(tmp_path):
    import json
    import shutil

    from lce_jump_env.control.folder import ModelFolderError

    d = tmp_path / "m"
    shutil.copytree(FOLDER, d)
    m = json.loads((d / "model.json").read_text())
    m["adaptive"]["nominal_rms"] = -1.0
    (d / "model.json").write_text(json.dumps(m))
    with pytest.raises(ModelFolderError, match="adaptive.nominal_rms must be a finite number"):
        lce_jump_env.load_policy(d)
    # a folder of before the gate: it loads with the gate off
    for k in ("nominal_rms", "nominal_noise"):
        m["adaptive"].pop(k)
    (d / "model.json").write_text(json.dumps(m))
    pol = lce_jump_env.load_policy(d)
    assert pol.settings["nominal_rms"] == 0.0 and pol.settings["nominal_noise"] is None
    assert pol.batch(2).nominal_rms == 0.0


def test_with_phi_unobserved_the_gate_passes_nominal_plants_and_not_plants_off_it(policy):
    """phi unobserved (the tables' prediction stands in for it, its residual does not count):
    four nominal plants are handed to the nominal table policy at the identification, four
    +-2 % plants (selection seeds 50000..) are identified."""
    k0 = policy.settings["id_beats"]
    for jitter, want in ((0.0, True), (0.02, False)):
        venv = gym.make_vec(policy.env_id, num_envs=4, vectorization_mode="vector_entry_point",
                            observe_phi=False, param_jitter=jitter)
        ctrl = policy.batch(4)
        try:
            obs, _ = venv.reset(seed=50000)
            ctrl.reset(list(range(4)))
            for _ in range(k0 + 1):
                a = ctrl.act_batch(obs)
                obs, *_ = venv.step(a.astype(np.float32))
        finally:
            venv.close()
        assert ctrl.blind.all()
        assert (ctrl.nominal == want).all(), (jitter, ctrl.nominal)
        assert (np.abs(ctrl.theta).max(1) > 0).all() != want
