"""DAgger from a shipped table (``agents.imitate --expert table``): the labels are the table's
own actions, its filter follows the actions taken, a ``normalize: false`` config is fitted on
the raw observations (the orbit's coordinates with ``obs_mode``) and continues in
``agents.train --init-from``; a wrong teacher is refused with a message that names it."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env  # noqa: F401  (registers the envs)
from lce_jump_env.control.policies import MODELS, load_policy

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[1]
TABLE = MODELS / "table_period1_apex"
needs_table = pytest.mark.skipif(not (TABLE / "model.json").is_file(),
                                 reason="no shipped table_period1_apex")


def _config(tmp_path: Path, env_id: str, env_kwargs: str) -> str:
    p = tmp_path / "cfg.yaml"
    p.write_text(f"{env_id}:\n  n_envs: 2\n  n_timesteps: 256\n  policy: MlpPolicy\n"
                 f"  normalize: false\n  policy_kwargs: {{net_arch: [16], log_std_init: -2.0}}\n"
                 f"  env_kwargs: {env_kwargs}\n  n_steps: 64\n  batch_size: 64\n"
                 f"  gamma: 0.99\n")
    return str(p)


@needs_table
def test_table_dagger_labels_are_the_tables_actions_and_the_policy_sees_the_orbit(tmp_path):
    from agents.imitate import DAGGER_SEED, main

    run = tmp_path / "dagger"
    cfg = _config(tmp_path, "LCEBalloonJumpApex-v0",
                  "{obs_mode: orbit_state, task_kwargs: {dense: 10.0}}")
    assert main(["--env", "LCEBalloonJumpApex-v0", "--config", cfg, "--expert", "table",
                 "--table-model", "table_period1_apex", "--rounds", "1", "--n-envs", "2",
                 "--epochs", "1", "--run-dir", str(run), "--no-progress-bar"]) == 0
    d = np.load(run / "dagger" / "round_0.npz")
    assert d["obs"].shape == (120, 2, 15)  # the orbit's 5 coordinates and the state's 10
    # round 0: the table acts; its labels are what the table does on those seeds by itself
    venv = gym.make_vec("LCEBalloonJumpApex-v0", num_envs=2, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=DAGGER_SEED)
    ctrl = load_policy("table_period1_apex").batch(2)
    ctrl.reset([DAGGER_SEED, DAGGER_SEED + 1])
    acts = []
    for _ in range(120):
        a = ctrl.act_batch(obs)
        acts.append(a)
        obs, *_ = venv.step(a.astype(np.float32))
    venv.close()
    np.testing.assert_allclose(d["act"], np.array(acts))
    assert d["success"].all()  # the teacher takes both from the chaos onto the orbit
    assert not (run / "vecnormalize.npz").exists()  # normalize: false, the raw observations
    meta = json.loads((run / "meta.json").read_text())
    assert "TablePolicy(table_period1_apex" in meta["dagger"]["expert"]
    # the distilled model is a PPO policy of the registered env's observation (it makes the
    # orbit's coordinates itself), and PPO continues from its weights
    pol = load_policy(run)
    assert pol.env_id == "LCEBalloonJumpApex-v0" and "obs_mode" not in pol.env_kwargs
    assert pol.forward(np.zeros((3, 10), np.float32)).shape == (3, 1)
    from stable_baselines3 import PPO

    from agents.lib.config import load_config
    from agents.lib.training import init_weights
    from lce_jump_env.envs.vector import make_sb3_vec_env

    c = load_config(cfg, "ppo", "LCEBalloonJumpApex-v0")
    model = PPO(c.policy, make_sb3_vec_env(c.env_id, n_envs=2, **c.env_kwargs), device="cpu",
                **c.model_kwargs())
    init_weights(model, run)
    x = np.random.default_rng(0).normal(size=(4, 10)).astype(np.float32)
    from lce_jump_env.envs.orbit import ORBITS, orbit_observation

    a, _ = model.predict(orbit_observation(x, ORBITS["apex"], True), deterministic=True)
    np.testing.assert_allclose(np.clip(a, -1, 1), pol.forward(x), atol=1e-5)


@needs_table
def test_the_tables_filter_is_told_the_action_taken():
    from agents.imitate import TableExpert

    # a table teaches where its problem is posed from another start (capture)
    TableExpert("table_period1_apex", "LCEBalloonJumpApexCapture-v0")
    ex = TableExpert("table_period1_apex", "LCEBalloonJumpApex-v0")
    venv = gym.make_vec("LCEBalloonJumpApex-v0", num_envs=2, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=3)
    ex.reset([3, 4])
    a = ex.act_batch(obs, [])
    assert ex.ctrl.filter is not None  # the shipped table filters phi
    np.testing.assert_allclose(ex.ctrl.filter.a, a.reshape(-1))
    ex.taken(np.array([[0.25], [-3.0]]))
    np.testing.assert_allclose(ex.ctrl.filter.a, [0.25, -1.0])  # as the env clips it
    venv.close()


@needs_table
def test_a_wrong_table_is_refused_with_its_name(tmp_path, capsys):
    from agents.imitate import main

    cfg = _config(tmp_path, "LCEBalloonJumpCycle-v0", "{}")
    common = ["--config", cfg, "--expert", "table", "--rounds", "1", "--n-envs", "1",
              "--no-progress-bar"]
    # a table of another env
    assert main(["--env", "LCEBalloonJumpCycle-v0", "--table-model", "table_period1_apex",
                 "--run-dir", str(tmp_path / "a")] + common) == 2
    err = capsys.readouterr().err
    assert "--table-model: table (table_period1_apex)" in err and "decision" in err
    # not a table
    assert main(["--env", "LCEBalloonJumpCycle-v0", "--table-model", "ppo_orbit_hold",
                 "--run-dir", str(tmp_path / "b")] + common) == 2
    assert "not an agents.tabulate table" in capsys.readouterr().err
    # no such folder
    assert main(["--env", "LCEBalloonJumpCycle-v0", "--table-model", str(tmp_path / "none"),
                 "--run-dir", str(tmp_path / "c")] + common) == 2
    assert "no model folder" in capsys.readouterr().err


@needs_table
def test_the_guided_label_is_the_tables_unless_a_near_equal_candidate_is_nearer_the_policy():
    from agents.imitate import TableExpert

    venv = gym.make_vec("LCEBalloonJumpApex-v0", num_envs=8, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=5)
    own = TableExpert("table_period1_apex", "LCEBalloonJumpApex-v0")
    own.reset(range(8))
    a_own = own.act_batch(obs, []).reshape(-1)
    # the prior at the table's own action: every margin keeps it
    guided = TableExpert("table_period1_apex", "LCEBalloonJumpApex-v0", margin=0.3)
    guided.reset(range(8))
    np.testing.assert_allclose(guided.act_batch(obs, [], prior=a_own).reshape(-1), a_own)
    # a margin past every value gap: the candidate nearest the prior (the start is in the
    # chaos, far from the orbit's hold)
    wide = TableExpert("table_period1_apex", "LCEBalloonJumpApex-v0", margin=1e9)
    wide.reset(range(8))
    prior = np.linspace(-0.93, 0.97, 8)
    assert (wide.ctrl.fvi.rew.q(wide.ctrl.estimate(obs)) > 1).all()
    wide.reset(range(8))
    np.testing.assert_allclose(wide.act_batch(obs, [], prior=prior).reshape(-1),
                               np.round(prior, 1))
    with pytest.raises(ValueError, match="--table-margin"):
        TableExpert("table_period1_apex", "LCEBalloonJumpApex-v0", margin=-1.0)
    venv.close()


def test_fit_near_fits_the_action_to_the_labels_near_the_orbit_only():
    from stable_baselines3 import PPO

    from agents.imitate import fit
    from lce_jump_env.envs.vector import make_sb3_vec_env

    venv = make_sb3_vec_env("LCEBalloonJumpApexCapture-v0", n_envs=2, obs_mode="orbit")
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (64, 2, 5)).astype(np.float32)
    obs[32:, :, 0] = 10.0  # the second half far off
    x = obs.reshape(-1, 5)

    def fitted(far_label: float, near: float | None) -> np.ndarray:
        act = np.where(np.arange(64)[:, None, None] < 32, -0.5, far_label) * np.ones((64, 2, 1))
        data = [{"obs": obs, "act": act, "rew": np.zeros((64, 2)), "success": np.zeros(2, bool)}]
        model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [16]})
        stats = fit(model, None, data, 0.99, 30, 0, -2.0, near)
        assert stats["fitted"] == (128 if near is None else 64)
        return model.predict(x, deterministic=True)[0]

    # with near, the far labels do not move the actor at all (the same fit, bit for bit)
    np.testing.assert_array_equal(fitted(0.9, 5.0), fitted(-0.9, 5.0))
    assert np.abs(fitted(0.9, None) - fitted(-0.9, None)).max() > 0.1  # without, they do
    # far_label: the far states are fitted to that constant, whatever their labels
    act = np.where(np.arange(64)[:, None, None] < 32, -0.5, 0.9) * np.ones((64, 2, 1))
    data = [{"obs": obs, "act": act, "rew": np.zeros((64, 2)), "success": np.zeros(2, bool)}]
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [16]})
    stats = fit(model, None, data, 0.99, 300, 0, -2.0, 5.0, far_label=0.0)
    assert stats["fitted"] == 128
    far = model.predict(obs[32:].reshape(-1, 5), deterministic=True)[0]
    assert np.abs(far).max() < 0.2  # 0, not the labels' 0.9
    venv.close()


def test_fit_near_needs_the_orbit_coordinates(tmp_path, capsys):
    from agents.imitate import main

    cfg = _config(tmp_path, "LCEBalloonJumpPeriod2Cycle-v0", "{}")
    assert main(["--env", "LCEBalloonJumpPeriod2Cycle-v0", "--config", cfg, "--expert", "table",
                 "--table-model", "table_period2_cycle", "--fit-near", "3", "--rounds", "1",
                 "--n-envs", "1", "--run-dir", str(tmp_path / "a"), "--no-progress-bar"]) == 2
    assert "--fit-near needs obs_mode" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--fit-near", "0", "--run-dir", str(tmp_path / "b")])
    with pytest.raises(SystemExit):  # --far-label without --fit-near
        main(["--far-label", "0", "--run-dir", str(tmp_path / "c")])
