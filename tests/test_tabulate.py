"""The table of the beat (lce_jump_env.control.beattable) and its policy (agents.tabulate, TablePolicy):
exact successors, Jacobians that predict a perturbed beat, the stored precision, a run that
resumes and exports, a policy that acts from the observation alone and row by row, and the
errors of bad settings and broken folders."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import agents
import lce_jump_env  # noqa: F401
from agents import tabulate
from lce_jump_env.control.beattable import BeatTable, TableLookahead, table_rows
from agents.lib.episodes import run_episodes, run_single
from lce_jump_env.control.lookahead import FVIController, OneBeat
from lce_jump_env.control.policies import TablePolicy
from lce_jump_env.plant import SECTION_IDX, plant_of

FVI = Path(__file__).resolve().parent.parent / "lce_jump_env" / "models" / "fvi_period1_cycle"
TINY = dict(value=str(FVI), rounds=1, n_envs=3, eval_episodes=2)
CANDS = np.linspace(-1, 1, 5)


@pytest.fixture(scope="module")
def chaos_snapshot():
    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=6, vectorization_mode="vector_entry_point")
    venv.reset(seed=11)
    for _ in range(15):
        venv.step(np.zeros((6, 1), np.float32))
    core = plant_of(venv, "test")
    yield core.snapshot(), core.config
    venv.close()


def test_rows_hold_the_exact_beat_and_jacobians_that_predict_a_perturbed_one(chaos_snapshot):
    snap, config = chaos_snapshot
    rows = table_rows(snap, config, CANDS, eps=1e-6, rows=4)
    F, ok = OneBeat(config, CANDS)(snap)
    assert rows["ok"].all() and rows["J"].shape == (6, 5, 4, 4)
    np.testing.assert_array_equal(rows["F"], F)
    np.testing.assert_array_equal(rows["X"], snap["S"][:, SECTION_IDX])
    # a beat from a state moved by 1e-4: the linear prediction is far closer than the old one
    rng = np.random.default_rng(0)
    d = 1e-4 * rng.standard_normal((6, 4)) * np.array([1.0, 1.0, 0.3, 0.15])
    moved = {k: v.copy() for k, v in snap.items()}
    moved["S"][:, SECTION_IDX] += d
    Fm, okm = OneBeat(config, CANDS)(moved)
    lin = F + np.einsum("nckl,nl->nck", rows["J"], d)
    e_lin, e_const = np.abs(lin - Fm).max(-1), np.abs(F - Fm).max(-1)
    good = okm & (e_const > 1e-6)
    assert good.sum() >= 20
    assert np.median(e_lin[good] / e_const[good]) < 0.05


def test_the_table_predicts_from_its_nearest_row_at_the_stored_precision(chaos_snapshot, tmp_path):
    snap, config = chaos_snapshot
    rows = table_rows(snap, config, CANDS)
    scale = np.array([2.0, 3.0, 0.3, 0.1])
    t = BeatTable(rows["X"], rows["F"], rows["J"], rows["ok"], scale)
    pred, ok, dist = t.predict(rows["X"])
    np.testing.assert_array_equal(pred, rows["F"].astype(np.float32).astype(np.float64))
    assert (dist == 0).all() and ok.all()
    # a point near row 2 is predicted from row 2 with its stored Jacobian
    x = rows["X"][2] + 1e-5
    p2, _, _ = t.predict(x[None])
    J16 = rows["J"][2].astype(np.float16).astype(np.float64)
    np.testing.assert_allclose(p2[0], t.F[2] + J16 @ np.full(4, 1e-5), rtol=0, atol=1e-12)
    t.save(tmp_path / "t.npz")
    t2 = BeatTable.load(tmp_path / "t.npz")
    np.testing.assert_array_equal(t2.predict(rows["X"] + 1e-5)[0], t.predict(rows["X"] + 1e-5)[0])
    with pytest.raises(ValueError, match="do not fit"):
        BeatTable(rows["X"], rows["F"][:, :3], rows["J"], rows["ok"], scale)
    with pytest.raises(ValueError, match="scale"):
        BeatTable(rows["X"], rows["F"], rows["J"], rows["ok"], np.array([1.0, 0.0, 1.0, 1.0]))
    with pytest.raises(FileNotFoundError, match="agents.tabulate"):
        BeatTable.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "bad.npz", X=rows["X"])
    with pytest.raises(ValueError, match="lacks"):
        BeatTable.load(tmp_path / "bad.npz")
    with pytest.raises(ValueError, match="candidates"):
        TableLookahead(t, FVIController.load(FVI, hold_q=1.0))  # 5 candidates, fvi has 21


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tab") / "run"
    meta = tabulate.train(tabulate.TableConfig(**TINY), out, progress=False)
    return out, meta


def test_a_run_writes_its_folder_resumes_and_exports(tiny_run, tmp_path):
    out, meta = tiny_run
    for f in ("config.json", "meta.json", "model.json", "best_value.pt", "rows_000.npz"):
        assert (out / f).is_file(), f
    assert [r["round"] for r in meta["rounds"]] == [0] and meta["status"] == "finished"
    r0 = meta["rounds"][0]
    assert r0["rows"] == r0["new_rows"] > 0 and 0 <= r0["eval_success"] <= 1
    # only states outside the LQR's window are rows
    fv = FVIController.load(out)
    with np.load(out / "rows_000.npz") as d:
        assert (fv.rew.q(d["X"]) >= 1.0).all()
        assert d["J"].dtype == np.float16 and d["F"].dtype == np.float32
    meta2 = tabulate.train(tabulate.TableConfig(**{**TINY, "rounds": 2}), out, progress=False)
    assert [r["round"] for r in meta2["rounds"]] == [0, 1] and len(meta2["commands"]) == 2
    assert meta2["rounds"][1]["rows"] == r0["rows"] + meta2["rounds"][1]["new_rows"]
    with pytest.raises(ValueError, match="other settings"):
        tabulate.train(tabulate.TableConfig(**{**TINY, "eps": 1e-6}), out, progress=False)
    dest = tabulate.export(out, tmp_path / "model")
    assert not list(dest.glob("rows_*"))
    m = json.loads((dest / "model.json").read_text())
    assert m["kind"] == "table" and m["table_rows"] == meta2["rounds"][m["table_round"]]["rows"]
    pol = lce_jump_env.load_policy(dest)
    assert isinstance(pol, TablePolicy) and not pol.needs_simulator
    assert len(pol.table) == m["table_rows"]
    with pytest.raises(FileNotFoundError, match="meta.json"):
        tabulate.export(tmp_path / "nothing", tmp_path / "x")
    wide = tabulate.export(out, tmp_path / "wide", hold_q=3.0)
    assert lce_jump_env.load_policy(wide).controller.hold_q == 3.0
    with pytest.raises(ValueError, match="hold_q"):
        tabulate.export(out, tmp_path / "neg", hold_q=-1.0)


def test_keep_disagree_keeps_only_the_states_where_the_table_decides_otherwise(tmp_path):
    from lce_jump_env.control.beattable import best_candidate

    out = tmp_path / "dis"
    kw = {**TINY, "rounds": 2, "n_envs": 4, "keep": "disagree"}
    meta = tabulate.train(tabulate.TableConfig(**kw), out, progress=False)
    r1 = meta["rounds"][1]
    assert 0 < r1["new_rows"] < r1["visited"]
    fv = FVIController.load(out, hold_q=1.0)
    scale = np.asarray(meta["scale"])
    with np.load(out / "rows_000.npz") as d0, np.load(out / "rows_001.npz") as d1:
        t0 = BeatTable(d0["X"], d0["F"], d0["J"], d0["ok"], scale)
        exact = best_candidate(fv, d1["F"].astype(np.float64), d1["ok"])
        assert (TableLookahead(t0, fv).choice(d1["X"]) != exact).all()
    with pytest.raises(ValueError, match="keep"):
        tabulate.TableConfig(keep="some")


def test_the_policy_acts_from_the_observation_row_by_row(tiny_run):
    out, _ = tiny_run
    tabulate.export(out, out.parent / "exported")
    pol = lce_jump_env.load_policy(out.parent / "exported")
    rng = np.random.default_rng(3)
    obs = rng.normal(size=(25, 7)).astype(np.float32) * 0.5
    one = np.concatenate([pol.forward(obs[i:i + 1]) for i in range(len(obs))])
    np.testing.assert_array_equal(one, pol.forward(obs))
    # outside the LQR's window an action is one of the fvi model's candidates
    a = pol.forward(obs)[:, 0]
    far = pol.controller.fvi.rew.q(pol.controller.section_state(obs)) >= 1.0
    assert far.sum() > 10
    assert np.isin(a[far], pol.controller.fvi.cands.astype(np.float64)).all()
    seeds = [20000, 20001, 20002]
    a, b = run_episodes(pol, seeds, steps=40), run_single(pol, seeds, steps=40)
    assert [x.as_dict() for x in a] == [y.as_dict() for y in b]
    with pytest.raises(ValueError, match="observations of shape"):
        pol.forward(np.zeros(7, np.float32))


@pytest.mark.parametrize("kw, err, match", [
    ({"rounds": 0}, ValueError, "rounds"),
    ({"n_envs": 2.5}, TypeError, "n_envs"),
    ({"eps": 0.0}, ValueError, "eps"),
    ({"eps": 0.5}, ValueError, "eps"),
    ({"hold_q": -1.0}, ValueError, "hold_q"),
    ({"value": 3}, TypeError, "value"),
])
def test_bad_settings_are_refused(kw, err, match):
    with pytest.raises(err, match=match):
        tabulate.TableConfig(**kw)


def test_a_missing_or_wrong_value_model_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="model.json"):
        tabulate.train(tabulate.TableConfig(**{**TINY, "value": str(tmp_path)}), tmp_path / "r",
                       progress=False)
    fq = tmp_path / "fqi"
    fq.mkdir()
    (fq / "model.json").write_text(json.dumps({"kind": "fqi"}))
    with pytest.raises(ValueError, match="agents.fvi model"):
        tabulate.train(tabulate.TableConfig(**{**TINY, "value": str(fq)}), tmp_path / "r2",
                       progress=False)
    bad = tmp_path / "kind"
    bad.mkdir()
    (bad / "model.json").write_text(json.dumps({"kind": "other"}))
    with pytest.raises(ValueError, match="kind"):
        TablePolicy(bad)


#: a shipped table on the r-max section (the period-2 one: its rows cover the states its policy
#: visits from the chaos)
SHIPPED = FVI.parent / "table_period2_cycle"


def _filtered_run(env_kwargs, n=8, beats=30, seed=20000):
    """(estimates - truth, sensed - truth) per beat (beats, n, 4) of the shipped table's policy
    with a filter that assumes 1e-4 of sensor noise."""
    pol = TablePolicy(SHIPPED)
    c = TableLookahead(pol.table, pol._fvi, pol.hold_q, sensor_noise=1e-4)
    venv = gym.make_vec(pol.env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        **pol.env_kwargs, **env_kwargs)
    obs, _ = venv.reset(seed=seed)
    core = plant_of(venv, "test")
    c.reset(list(range(n)))
    est, sensed = [], []
    for _ in range(beats):
        truth = core.S[:, SECTION_IDX].copy()
        a = c.act_batch(obs)
        est.append(c.filter.m - truth)
        sensed.append(c.section_state(obs) - truth)
        obs, *_ = venv.step(a.astype(np.float32))
    venv.close()
    return np.array(est), np.array(sensed)


def test_the_filter_takes_y_as_sensed_and_estimates_r_and_phi_far_below_the_noise():
    est, sensed = _filtered_run({"obs_noise": 1e-4})
    rms = lambda e: np.sqrt((e[5:] ** 2).mean((0, 1)))  # noqa: E731
    re, rs = rms(est), rms(sensed)
    # y and ydot: the sensed values (the table's y is not trusted); r and phi: the prediction's
    np.testing.assert_allclose(est[..., :2], sensed[..., :2], rtol=0, atol=1e-7)
    assert rs[2] > 2e-5 and rs[3] > 1e-5  # the noise is there
    assert re[2] < 0.25 * rs[2] and re[3] < 0.25 * rs[3], (re, rs)


def test_the_filter_finds_an_unobserved_phi_from_the_sensed_r():
    est, sensed = _filtered_run({"observe_phi": False}, beats=12)
    assert np.abs(sensed[:, :, 3]).max() > 1e-2  # phi reads its centre: far off
    assert np.abs(est[3:, :, 3]).max() < 1e-4


def test_a_filtered_policy_acts_row_by_row_and_needs_a_reset(tiny_run, tmp_path):
    out, _ = tiny_run
    dest = tabulate.export(out, tmp_path / "filtered", sensor_noise=1e-4)
    assert json.loads((dest / "model.json").read_text())["sensor_noise"] == 1e-4
    pol = lce_jump_env.load_policy(dest)
    assert pol.sensor_noise == 1e-4 and "Kalman" in pol.description
    seeds = [20000, 20001, 20002]
    kw = {"obs_noise": 1e-4}
    a = run_episodes(pol, seeds, steps=30, env_kwargs=kw)
    b = run_single(pol, seeds, steps=30, env_kwargs=kw)
    assert [x.as_dict() for x in a] == [y.as_dict() for y in b]
    c = pol.batch(2)
    with pytest.raises(RuntimeError, match="reset"):
        c.act_batch(np.zeros((3, 7), np.float32))
    with pytest.raises(ValueError, match="sensor_noise"):
        tabulate.export(out, tmp_path / "neg", sensor_noise=-1e-4)
    with pytest.raises(ValueError, match="sensor_noise"):
        TableLookahead(pol.table, pol._fvi, 1.0, sensor_noise=float("nan"))


# ----------------------------------------------------------------------------------------------
# the apex section: rows on (y, r, rdot, phi), the policy reads y from the apex record
# ----------------------------------------------------------------------------------------------
APEX = {"decision": "apex"}


def test_apex_rows_hold_the_exact_jump_and_jacobians_that_predict_a_perturbed_one():
    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=6, vectorization_mode="vector_entry_point",
                        **APEX)
    venv.reset(seed=11)
    for _ in range(15):
        venv.step(np.zeros((6, 1), np.float32))
    core = plant_of(venv, "test")
    snap, config = core.snapshot(), core.config
    venv.close()
    cols = [0, 2, 3, 4]
    rows = table_rows(snap, config, CANDS, eps=1e-6, rows=4)
    np.testing.assert_array_equal(rows["X"], snap["S"][:, cols])
    assert np.abs(snap["S"][:, 1]).max() < 1e-12  # on the section: ydot = 0
    rng = np.random.default_rng(0)
    d = 1e-4 * rng.standard_normal((6, 4)) * np.array([1.0, 0.3, 0.3, 0.15])
    moved = {k: v.copy() for k, v in snap.items()}
    moved["S"][:, cols] += d
    Fm, okm = OneBeat(config, CANDS)(moved)
    lin = rows["F"] + np.einsum("nckl,nl->nck", rows["J"], d)
    e_lin, e_const = np.abs(lin - Fm).max(-1), np.abs(rows["F"] - Fm).max(-1)
    good = okm & rows["ok"] & (e_const > 1e-6)
    assert good.sum() >= 20
    assert np.median(e_lin[good] / e_const[good]) < 0.05


def test_an_apex_table_policy_reads_the_height_from_the_apex_record(tmp_path):
    from agents import fvi

    value = tmp_path / "fvi_apex"
    fvi.train(fvi.FVIConfig(rounds=1, env_kwargs=APEX, n_random_envs=4, n_near=40, iters_first=2,
                            iters=1, epochs=1, eval_episodes=2, hidden=8), value, progress=False)
    out = tmp_path / "table_apex"
    tabulate.train(tabulate.TableConfig(value=str(value), rounds=1, n_envs=3, eval_episodes=2),
                   out, progress=False)
    model = json.loads((out / "model.json").read_text())
    assert model["section_columns"] == [0, 2, 3, 4] and "apex height" in model["features"]
    with np.load(out / "rows_000.npz") as d:
        assert len(d["X"]) > 0 and np.abs(d["X"][:, 2]).max() > 1e-3  # rdot is a coordinate
    tabulate.export(out, tmp_path / "exported", sensor_noise=1e-4)
    pol = lce_jump_env.load_policy(tmp_path / "exported")
    assert (pol.env_id, pol.env_kwargs) == ("LCEBalloonJumpApex-v0", {})
    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        obs_noise=1e-4, **APEX)
    obs, _ = venv.reset(seed=5)
    c = pol.batch(2)
    x = c.section_state(obs)
    np.testing.assert_allclose(x[:, 0], obs[:, 6].astype(np.float64) * 2.0 + 3.0)
    np.testing.assert_allclose(x[:, 1:], obs[:, [2, 3, 4]].astype(np.float64) * [0.3, 0.6, 0.15]
                               + [1.1, 0.0, 0.15])
    # the apex record is read with the height sensor's noise (2 observation scales of 1e-4)
    assert c.filter.R[0, 0] == pytest.approx((1e-4 * 2.0) ** 2)
    # the height and phi filtered, r and rdot taken as sensed
    assert (c.filter.model_var[1:3] >= 1.0).all() and (c.filter.model_var[[0, 3]] < 1e-6).all()
    c.reset([0, 1])
    a = c.act_batch(obs)
    assert a.shape == (2, 1) and np.isfinite(a).all()
    venv.close()
    with pytest.raises(ValueError, match=r"shape \(n, >= 7\)"):
        c.section_state(np.zeros((2, 5), np.float32))
