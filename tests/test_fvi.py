"""Fitted value iteration (agents.fvi): settings, a tiny run that resumes, the lookahead's hold
of the orbit, and the shipped value's claim on benchmark seeds."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env

pytest.importorskip("torch")

from agents import fvi  # noqa: E402
from lce_jump_env.control.controllers import rollout  # noqa: E402
from lce_jump_env.control.lookahead import FVIController  # noqa: E402

MODEL = Path(__file__).resolve().parents[1] / "lce_jump_env" / "models" / "fvi_period1_cycle"
TINY = dict(n_random_envs=4, n_near=40, iters_first=2, iters=1, epochs=1, eval_episodes=2,
            n_policy_envs=2, hidden=16)


@pytest.mark.parametrize("kw, word", [({"gamma": 1.0}, "gamma"), ({"n_candidates": 1}, "n_candidates"),
                                      ({"explore_eps": 2.0}, "explore_eps"), ({"rounds": 0}, "rounds"),
                                      ({"lr": float("nan")}, "lr")])
def test_config_rejects_bad_values(kw, word):
    with pytest.raises(ValueError, match=word):
        fvi.FVIConfig(**kw)


def test_config_rejects_non_numbers():
    with pytest.raises(TypeError, match="gamma must be a number"):
        fvi.FVIConfig(gamma="abc")
    with pytest.raises(TypeError, match="FVIConfig.rounds must be an integer"):
        fvi.FVIConfig(rounds=2.5)
    with pytest.raises(TypeError, match="FVIConfig.seed must be an integer"):
        fvi.FVIConfig(seed=True)


def test_config_rejects_unknown_keys():
    with pytest.raises(ValueError, match="unknown FVIConfig keys .*bogus"):
        fvi.FVIConfig.from_dict({"bogus": 1})


def test_tiny_run_writes_its_folder_and_resumes(tmp_path):
    out = tmp_path / "run"
    m1 = fvi.train(fvi.FVIConfig(rounds=1, **TINY), out, progress=False)
    assert [r["round"] for r in m1["rounds"]] == [0]
    for f in ("config.json", "meta.json", "model.json", "value.pt", "best_value.pt", "data.npz",
              "rng.pt"):
        assert (out / f).is_file(), f
    n0 = m1["rounds"][0]["states"]
    assert n0 == 4 * gym.spec("LCEBalloonJumpCycle-v0").max_episode_steps + 40
    m2 = fvi.train(fvi.FVIConfig(rounds=2, **TINY), out, progress=False)
    assert [r["round"] for r in m2["rounds"]] == [0, 1]
    assert m2["rounds"][1]["states"] > n0  # the policy's own states were added
    assert m2["wall_seconds_total"] >= m1["wall_seconds_total"]
    assert len(m2["commands"]) == 2
    m3 = fvi.train(fvi.FVIConfig(rounds=1, **TINY), out, progress=False)  # nothing to add
    assert m3 == m2 and json.loads((out / "config.json").read_text())["rounds"] == 2
    with pytest.raises(ValueError, match="other settings"):
        fvi.train(fvi.FVIConfig(rounds=2, **{**TINY, "gamma": 0.9}), out, progress=False)
    with pytest.raises(SystemExit) as e:  # the CLI refuses to continue with another seed
        fvi.main(["--out", str(out), "--rounds", "3", "--seed", "5"])
    assert e.value.code == 2
    dest = fvi.export(out, tmp_path / "exported")
    ctrl = FVIController.load(dest)
    assert ctrl.cands.size == 21 and ctrl.gamma == 0.95
    assert not (dest / "data.npz").exists()


def test_a_resumed_run_is_bit_identical_to_an_uninterrupted_one(tmp_path):
    import torch

    whole, split = tmp_path / "whole", tmp_path / "split"
    fvi.train(fvi.FVIConfig(rounds=2, **TINY), whole, progress=False)
    fvi.train(fvi.FVIConfig(rounds=1, **TINY), split, progress=False)
    fvi.train(fvi.FVIConfig(rounds=2, **TINY), split, progress=False)
    a = torch.load(whole / "value.pt", weights_only=True)
    b = torch.load(split / "value.pt", weights_only=True)
    assert all(torch.equal(a[k], b[k]) for k in a)
    (split / "rng.pt").unlink()  # without the generator's state the minibatches differ
    fvi.train(fvi.FVIConfig(rounds=1, **TINY), tmp_path / "again", progress=False)
    (tmp_path / "again" / "rng.pt").unlink()
    fvi.train(fvi.FVIConfig(rounds=2, **TINY), tmp_path / "again", progress=False)
    c = torch.load(tmp_path / "again" / "value.pt", weights_only=True)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_load_and_attach_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="model.json"):
        FVIController.load(tmp_path)
    with pytest.raises(FileNotFoundError, match="not a finished"):
        fvi.export(tmp_path, tmp_path / "x")
    ctrl = FVIController(None, {"x_star": [0] * 4, "P": np.eye(4).tolist(), "rho": 1.0,
                                    "gamma": 0.9, "n_candidates": 5})
    venv = gym.make_vec("LCEBalloonJump-v0", num_envs=1, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match="decision='cycle'"):
        ctrl.attach(venv)
    venv.close()
    with pytest.raises(RuntimeError, match="attach"):
        FVIController(None, {"x_star": [0] * 4, "P": np.eye(4).tolist(), "rho": 1.0,
                                 "gamma": 0.9, "n_candidates": 5}).act_batch(None)


def test_lookahead_on_the_reward_holds_the_orbit_nearby_and_not_far():
    res = fvi.hold_window(scales=(1e-4, 3e-2), n=6)
    assert res[1e-4]["lookahead"] == 1.0 and res[1e-4]["lqr"] == 1.0
    assert res[3e-2]["lookahead"] < 0.5  # far from the orbit the reward alone is no guide


@pytest.mark.skipif(not (MODEL / "model.json").is_file(), reason="no shipped fvi model")
def test_hold_q_hands_over_to_the_section_lqr_near_the_orbit():
    """With ``hold_q`` the controller acts with the clipped LQR ``-K (x - x*)`` of the sensed
    section state where its scaled cost-to-go is below ``hold_q``, and with the lookahead
    elsewhere (the same actions as without it)."""
    from lce_jump_env.plant import SECTION_IDX, plant_of

    venv = gym.make_vec("LCEBalloonJumpCapture-v0", num_envs=16,
                        vectorization_mode="vector_entry_point", obs_noise=1e-4)
    obs, _ = venv.reset(seed=3)
    plain, hyb = FVIController.load(MODEL), FVIController.load(MODEL, hold_q=1.0)
    plain.attach(venv)
    hyb.attach(venv)
    a0, a1 = plain.act_batch(obs)[:, 0], hyb.act_batch(obs)[:, 0]
    x = plant_of(venv).sensor_state()[:, SECTION_IDX]
    near = hyb.rew.q(x) < 1.0
    assert near.any() and (~near).any()  # the capture starts lie on both sides
    assert np.array_equal(a1[~near], a0[~near])
    lqr = np.clip(-(x - hyb.rew.xs) @ hyb.K, -1, 1)
    assert np.array_equal(a1[near], lqr[near]) and not np.array_equal(a1[near], a0[near])
    with pytest.raises(ValueError, match="hold_q"):
        FVIController.load(MODEL, hold_q=-1.0)


@pytest.mark.skipif(not (MODEL / "model.json").is_file(), reason="no shipped fvi model")
def test_shipped_value_stabilises_period_one_from_chaos():
    """The benchmark's claim (docs/benchmark.md, period1_cycle/fvi) on its first 4 seeds."""
    meta = json.loads((MODEL / "meta.json").read_text())
    assert meta["wall_seconds_total"] < 30 * 60
    eps = rollout("LCEBalloonJumpCycle-v0", FVIController.load(MODEL), 20_000, 4)
    assert sum(bool(e.success) for e in eps) >= 3
    assert all(e.actions.std() > 0 for e in eps)  # it controls: the light is not held
    from lce_jump_env.control.controllers import Batch, Constant

    free = rollout("LCEBalloonJumpCycle-v0", Batch(lambda: Constant(0.0), 4), 20_000, 4)
    assert not any(e.success for e in free)  # the same seeds left alone stay chaotic


@pytest.mark.skipif(not (MODEL / "model.json").is_file(), reason="no shipped fvi model")
def test_evaluate_runs_on_the_fvi_folder(tmp_path, capsys):
    from agents.evaluate import main

    assert main([str(MODEL), "--episodes", "1", "--seed", "20000", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "fvi" in out and "uncontrolled" in out
    assert (tmp_path / "evaluate_time.png").is_file() and (tmp_path / "evaluate_poincare.png").is_file()
    # a planner plans on one env too (lce_jump_env.load_policy): the first episode as a video
    assert main([str(MODEL), "--episodes", "1", "--seed", "20000", "--video",
                 "--out", str(tmp_path / "v")]) == 0
    assert list((tmp_path / "v" / "video").glob("*.mp4"))


@pytest.mark.skipif(not (MODEL / "model.json").is_file(), reason="no shipped fvi model")
def test_dagger_takes_fvi_as_its_expert(tmp_path, capsys):
    from agents.imitate import main

    run = tmp_path / "dagger"
    cfg = str(Path(__file__).resolve().parents[1] / "configs" / "ppo_period1_curriculum.yaml")
    common = ["--env", "LCEBalloonJumpCycle-v0", "--config", cfg, "--expert", "fvi", "--rounds",
              "1", "--n-envs", "2", "--epochs", "1", "--no-progress-bar"]
    assert main(common + ["--fvi-model", str(tmp_path / "none"), "--run-dir", str(run)]) == 2
    assert "model.json" in capsys.readouterr().err
    assert main(common + ["--fvi-model", str(MODEL), "--run-dir", str(run)]) == 0
    d = np.load(run / "dagger" / "round_0.npz")
    assert d["act"].shape == (120, 2, 1) and np.abs(d["act"]).max() <= 1
    meta = json.loads((run / "meta.json").read_text())
    assert "FVIController" in meta["dagger"]["expert"]


@pytest.mark.skipif(not (MODEL / "model.json").is_file(), reason="no shipped fvi model")
def test_speed_table_counts_the_simulated_beats(monkeypatch):
    from lce_jump_env.control import mpc

    # a tiny planner keeps the test short; the beat count follows its settings
    monkeypatch.setattr("lce_jump_env.control.mpc.expert_for",
                        lambda *a, **k: mpc.MPCController(n_candidates=2, horizon=1, hold=1, tail=0,
                                                          iters=1))
    rows = {n: (t, b) for n, t, b in fvi.speed(MODEL, episodes=1, repeats=1)}
    assert rows["fvi"][1] == 21 and rows["mpc"][1] == 2
    assert rows["fvi"][0] > 0 and rows["mpc"][0] > 0


# ----------------------------------------------------------------------------------------------
# a stable period-2 orbit held by a constant (the fvi target of period2_cycle)
# ----------------------------------------------------------------------------------------------
P2_ENV = {"task_kwargs": {"period": 2}}


@pytest.fixture(scope="module")
def p2_cost():
    from lce_jump_env.control.lookahead import periodic_cost

    return periodic_cost("LCEBalloonJumpCycle-v0", 2, -0.8, P2_ENV)


def test_the_period_two_orbit_of_a_constant_is_found_and_is_stable(p2_cost):
    from lce_jump_env.control.section import periodic_orbit

    orb = periodic_orbit(env_kwargs=P2_ENV)
    x1, x2 = orb.points
    assert orb.residual < 1e-10 and np.abs(orb.multipliers).max() < 0.9
    assert np.abs(x1 - x2).max() > 0.1  # two distinct states: period 2, not period 1
    # the map carries each state to the other (A: its Jacobians, the product's eigenvalues)
    np.testing.assert_allclose(np.linalg.eigvals(orb.A[1] @ orb.A[0]), orb.multipliers)
    # the periodic Lyapunov equation of the cost, and q = 1 at deviations of HOLD_SCALE
    from lce_jump_env.control.lookahead import HOLD_SCALE, HOLD_WEIGHTS, OrbitReward

    P, A = np.asarray(p2_cost["P"]), orb.A
    for i in range(2):
        np.testing.assert_allclose(P[i], np.eye(4) + A[i].T @ P[(i + 1) % 2] @ A[i], rtol=1e-8)
    rew = OrbitReward({**p2_cost, "scale": [1.0] * 4})
    rng = np.random.default_rng(0)
    d = HOLD_SCALE * HOLD_WEIGHTS * rng.standard_normal((20000, 4))
    pts = np.asarray(p2_cost["x_star"])
    q_own = [rew._qs(x + d)[:, i].mean() for i, x in enumerate(pts)]  # each state's own q
    assert abs(np.mean(q_own) - 1.0) < 0.03
    assert (rew.q(pts[0] + d) <= rew._qs(pts[0] + d)[:, 0]).all()  # q: the least of the two
    assert rew.nearest(np.asarray(p2_cost["x_star"])).tolist() == [0, 1]
    np.testing.assert_array_equal(rew.q(np.asarray(p2_cost["x_star"])), [0.0, 0.0])


def test_the_hold_law_of_a_constant_held_orbit_is_the_constant(p2_cost):
    import torch

    model = {**p2_cost, "gamma": 0.95, "n_candidates": 21, "hidden": 4, "scale": [1.0] * 4}
    ctrl = FVIController(torch.nn.Sequential(torch.nn.Linear(5, 1)), model, hold_q=1.0)
    x = np.asarray(p2_cost["x_star"]) + 1e-4
    np.testing.assert_array_equal(ctrl.hold_law(x), [-0.8, -0.8])
    # held by the constant from near its states, the orbit's episodes succeed on period 2
    from agents.fvi import _rollout_from

    rng = np.random.default_rng(1)
    X = np.repeat(np.asarray(p2_cost["x_star"]), 4, axis=0) + 3e-3 * rng.standard_normal((8, 4))
    st = np.column_stack([X[:, 0], X[:, 1], X[:, 2], np.zeros(8), X[:, 3]])
    hold_only = FVIController(torch.nn.Sequential(torch.nn.Linear(5, 1)), model, hold_q=1e12)
    assert _rollout_from("LCEBalloonJumpCycle-v0", hold_only, st, 0, P2_ENV) == 1.0
    # a constant that is not the orbit's does not hold it (the test can fail)
    other = FVIController(torch.nn.Sequential(torch.nn.Linear(5, 1)),
                          {**model, "hold_action": 0.0}, hold_q=1e12)
    assert _rollout_from("LCEBalloonJumpCycle-v0", other, st, 0, P2_ENV) < 0.5


def test_a_tiny_period_two_run_targets_both_states_and_names_its_task(tmp_path):

    out = tmp_path / "p2"
    cfg = fvi.FVIConfig(rounds=1, env_kwargs=P2_ENV, orbit={"period": 2, "action": -0.8}, **TINY)
    fvi.train(cfg, out, progress=False)
    m = json.loads((out / "model.json").read_text())
    assert np.asarray(m["x_star"]).shape == (2, 4) and m["hold_action"] == -0.8
    assert m["env_kwargs"] == P2_ENV
    pol = lce_jump_env.load_policy(fvi.export(out, tmp_path / "model"))
    assert (pol.env_id, pol.env_kwargs) == ("LCEBalloonJumpPeriod2Cycle-v0", {}) and pol.needs_simulator


@pytest.mark.parametrize("orbit, err", [({"period": 2}, "orbit must be"),
                                        ({"period": 2, "action": -0.8, "x": 1}, "orbit must be"),
                                        ({"period": 0, "action": -0.8}, "period"),
                                        ({"period": 2, "action": 3.0}, "action")])
def test_bad_orbits_are_refused(orbit, err):
    with pytest.raises(ValueError, match=err):
        fvi.FVIConfig(orbit=orbit)
    with pytest.raises(TypeError, match="env_kwargs"):
        fvi.FVIConfig(env_kwargs=[1])


def test_the_cli_reads_a_zoo_layout_config(tmp_path, capsys):
    import yaml

    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"LCEBalloonJumpCycle-v0": {
        **TINY, "env_kwargs": P2_ENV, "orbit": {"period": 2, "action": -0.8}, "rounds": 1}}))
    out = tmp_path / "run"
    assert fvi.main(["--config", str(cfg), "--out", str(out)]) == 0
    c = json.loads((out / "config.json").read_text())
    assert c["env_kwargs"] == P2_ENV and c["rounds"] == 1 and c["hidden"] == TINY["hidden"]
    shipped = Path(__file__).resolve().parents[1] / "configs" / "fvi_period2_cycle.yaml"
    from agents.lib.settings import load_settings_file

    assert fvi.FVIConfig.from_dict(load_settings_file(str(shipped), "FVIConfig")).orbit == \
        {"period": 2, "action": -0.8}
    bad = tmp_path / "bad.yaml"
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(SystemExit) as e:
        fvi.main(["--config", str(bad), "--out", str(tmp_path / "r2")])
    assert e.value.code == 2 and "mapping of FVIConfig" in capsys.readouterr().err


def test_an_orbit_that_is_not_there_or_not_stable_is_refused():
    from lce_jump_env.control.lookahead import periodic_cost
    from lce_jump_env.control.section import periodic_orbit

    # a = 0 is chaotic: no run settles on a period-2 orbit
    with pytest.raises(ValueError, match="settles on a period-2 orbit"):
        periodic_orbit(action=0.0, n=8)
    with pytest.raises(ValueError, match="action"):
        periodic_orbit(action=1.5)
    # the period-1 orbit at a = 0 (multiplier -2.34) is found from its start, and refused as
    # a constant-held target: it is unstable
    from lce_jump_env.envs.tasks import ORBIT_2505

    x0 = np.array(ORBIT_2505)[[0, 1, 2, 4]]
    orb = periodic_orbit(period=1, action=0.0, x0=x0)
    assert orb.residual < 1e-10 and np.abs(orb.multipliers).max() > 2.0
    import lce_jump_env.control.lookahead as la

    real = la.periodic_orbit
    la.periodic_orbit = lambda *a, **k: orb
    try:
        with pytest.raises(ValueError, match="not stable"):
            periodic_cost("LCEBalloonJumpCycle-v0", 1, 0.0)
    finally:
        la.periodic_orbit = real


# ----------------------------------------------------------------------------------------------
# the apex section (decision="apex": the state (y, r, rdot, phi), ydot = 0)
# ----------------------------------------------------------------------------------------------
def test_section_layout_and_full_states():
    from lce_jump_env.control.section import DEVIATION_WEIGHTS, full_states, section_layout

    assert section_layout("cycle") == ([0, 1, 2, 4], 3)
    assert section_layout("apex") == ([0, 2, 3, 4], 1)
    with pytest.raises(ValueError, match="decision='cycle'.*decision='apex'.*'fixed'"):
        section_layout("fixed")
    np.testing.assert_array_equal(DEVIATION_WEIGHTS[[0, 1, 2, 4]], [1.0, 1.0, 0.3, 0.15])
    S = full_states([[2.0, 1.0, -0.1, 0.2], [-0.5, 1.1, 0.0, 0.1]], "apex")
    np.testing.assert_array_equal(S, [[2.0, 0.0, 1.0, -0.1, 0.2], [0.0, 0.0, 1.1, 0.0, 0.1]])
    np.testing.assert_array_equal(full_states([1.0, 2.0, 3.0, 4.0]), [[1.0, 2.0, 3.0, 0.0, 4.0]])


def test_a_tiny_apex_run_acts_on_the_apex_section(tmp_path):
    """fvi with one decision per apex: the model names the apex columns and its orbit is the
    h = 2.505 one (y* = 2.505 at the apex); its controller refuses an env of another section."""
    out = tmp_path / "apex"
    m = fvi.train(fvi.FVIConfig(rounds=1, env_kwargs={"decision": "apex"}, **TINY), out,
                  progress=False)
    assert m["rounds"][0]["states"] == 4 * gym.spec("LCEBalloonJumpCycle-v0").max_episode_steps + 40
    model = json.loads((out / "model.json").read_text())
    assert model["section_columns"] == [0, 2, 3, 4]
    assert model["env_kwargs"] == {"decision": "apex"}
    assert abs(model["x_star"][0] - 2.505) < 1e-2 and model["section_residual"] < 1e-9
    ctrl = FVIController.load(out)
    assert ctrl.cols == [0, 2, 3, 4]
    eps = rollout("LCEBalloonJumpCycle-v0", ctrl, 3, 2, env_kwargs={"decision": "apex"})
    assert len(eps) == 2 and all(len(e.actions) > 50 and not e.sim_failed for e in eps)
    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=1, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match=r"section columns \[0, 2, 3, 4\].*env_kwargs"):
        FVIController.load(out).attach(venv)
    venv.close()


def test_at_an_apex_a_planner_reads_the_height_from_the_apex_record():
    """Under sensor noise the apex-section planner takes y from the apex record as the sensor
    read it (not the exact one) and ydot = 0; without noise the sensed state is the state to
    the last bit."""
    from lce_jump_env.control.lookahead import sensed_section
    from lce_jump_env.plant import plant_of

    for noise in (1e-4, 0.0):
        venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=3, vectorization_mode="vector_entry_point",
                            decision="apex", obs_noise=noise)
        obs, _ = venv.reset(seed=4)
        obs, *_ = venv.step(np.zeros((3, 1), np.float32))
        core = plant_of(venv)
        S = sensed_section(core, core.sensor_state())
        if noise:
            np.testing.assert_array_equal(S[:, 0], core.sensed_apexes())
            err = np.abs(S[:, 0] - core.recent_apexes(1)[:, 0])  # the reading, not the truth
            assert (err > 0).all() and err.max() < 10 * noise * 3 and (S[:, 1] == 0).all()
            assert np.abs(S[:, 2:] - core.S[:, 2:]).max() > 1e-6  # the rest stays sensed
        else:
            np.testing.assert_array_equal(S, core.S)
        venv.close()


def test_a_run_killed_after_its_last_round_is_finished_by_a_rerun(tmp_path, capsys):
    """A run killed between rounds (its meta without a final status) that already has the
    config's rounds is marked finished by the rerun, which adds nothing (the CLI reports it)."""
    out = tmp_path / "run"
    fvi.train(fvi.FVIConfig(rounds=1, **TINY), out, progress=False)
    meta = json.loads((out / "meta.json").read_text())
    for k in ("status", "best_eval_success"):
        meta.pop(k)
    (out / "meta.json").write_text(json.dumps(meta))
    m = fvi.train(fvi.FVIConfig(rounds=1, **TINY), out, progress=False)
    assert m["status"] == "finished" and m["best_eval_success"] == m["rounds"][0]["eval_success"]
    assert len(m["rounds"]) == 1
    assert json.loads((out / "meta.json").read_text())["status"] == "finished"
