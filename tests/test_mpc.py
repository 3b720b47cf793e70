"""The model-predictive controller plans on exact copies of the env and stabilises period-1
jumping out of chaos; DAgger distils it into a PPO model that ``agents.train`` continues."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env  # noqa: F401  (registers the envs)
from lce_jump_env.control.controllers import Batch, Constant, rollout
from lce_jump_env.plant import STATE_ARRAYS
from lce_jump_env.control.mpc import PERIODIC_TARGET, MPCConfig, MPCController

ROOT = Path(__file__).resolve().parent.parent


def test_config_rejects_bad_settings_by_name():
    with pytest.raises(ValueError, match="horizon"):
        MPCConfig(horizon=0)
    with pytest.raises(ValueError, match="elite_frac"):
        MPCConfig(elite_frac=1.5)
    with pytest.raises(ValueError, match="sigma_pair"):
        MPCConfig(sigma_pair=float("nan"))
    with pytest.raises(TypeError, match="either config"):
        MPCController(MPCConfig(), horizon=3)
    assert MPCConfig(horizon=2, hold=3, tail=4).length == 10


@pytest.mark.parametrize("env_kwargs, hold, tail", [({}, 7, 28), ({"decision": "cycle"}, 1, 4),
                                                   ({"decision": "apex"}, 1, 4)])
def test_the_expert_plans_in_blocks_of_a_beat(env_kwargs, hold, tail):
    """Seven decisions of 0.5 make a beat of the fixed-step env; one decision does on the
    cycle and apex variants."""
    from lce_jump_env.control.mpc import expert_for

    cfg = expert_for("LCEBalloonJump-v0", env_kwargs, PERIODIC_TARGET, 4).cfg
    assert (cfg.hold, cfg.tail, cfg.n_candidates) == (hold, tail, 4)


def test_needs_the_numba_vector_env():
    c = MPCController(n_candidates=4)
    with pytest.raises(TypeError, match="vector_entry_point"):
        c.attach(gym.make_vec("LCEBalloonJump-v0", num_envs=2, vectorization_mode="sync"))
    c.attach(gym.make("LCEBalloonJump-v0"))  # a single env plans on its one-row core
    assert c.sim.n == 4
    with pytest.raises(RuntimeError, match="attach"):
        MPCController().act_batch(np.zeros((1, 10)), [])


def test_copies_are_exact_and_leave_the_env_alone():
    venv = gym.make_vec("LCEBalloonJump-v0", num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=5)
    for _ in range(30):
        venv.step(np.zeros((2, 1), np.float32))
    c = MPCController(n_candidates=3, horizon=2, hold=2, tail=1, iters=1)
    c.attach(venv)
    c.reset([5, 6])
    before = {name: getattr(venv.core, name).copy() for name in STATE_ARRAYS}
    c.act_batch(None, [])
    for name in STATE_ARRAYS:  # planning touched only the private copies
        np.testing.assert_array_equal(getattr(venv.core, name), before[name])
    # a copy driven by the same actions as the env follows it bit for bit
    acts = np.array([[0.7], [-0.4]])
    c._rollout(np.array([0, 1]), np.repeat(acts, 3, axis=0).repeat(2, axis=1))
    for _ in range(c.cfg.length):
        venv.step(acts.astype(np.float32))
    np.testing.assert_array_equal(c.sim.S[[0, 3]], venv.core.S)
    np.testing.assert_array_equal(c.sim.HIST[[0, 3]], venv.core.HIST)
    venv.close()


def test_stabilises_period1_jumping_out_of_chaos():
    """The claim of docs/benchmark.md in small: uncontrolled, I = 0.51 jumps chaotically; the
    MPC (even with 16 candidates) brings it onto a period-1 orbit within one episode."""
    free = rollout("LCEBalloonJump-v0", Batch(lambda: Constant(0.0), 4), 20_000, 4)
    assert not any(e.success for e in free)
    assert all(np.std(e.apex[-10:]) > 0.1 for e in free)
    c = MPCController(n_candidates=16, h_target=PERIODIC_TARGET)
    eps = rollout("LCEBalloonJump-v0", c, 20_000, 4)
    assert sum(bool(e.success) for e in eps) >= 3
    for e in eps:
        if e.success:
            assert np.max(np.abs(np.diff(e.apex[-10:]))) < 0.05
    assert c.n_planned >= 4 * 800 // 7


def run(args, check=True):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True,
                       timeout=600, env=env)
    if check and p.returncode != 0:
        raise AssertionError(f"{args} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    return p


def test_dagger_writes_a_ppo_run_that_resumes(tmp_path):
    pytest.importorskip("stable_baselines3")
    d = tmp_path / "dagger"
    args = ["-m", "agents.imitate", "--rounds", "2", "--n-envs", "1", "--candidates", "4",
            "--epochs", "1", "--run-dir", str(d), "--no-progress-bar"]
    out = run(args).stdout
    assert "round 0 (expert, collected)" in out and "round 1 (policy, collected)" in out
    for name in ("model.zip", "vecnormalize.npz", "config.yaml", "meta.json",
                 "dagger/round_0.npz", "dagger/round_1.npz"):
        assert (d / name).is_file(), name
    rnd = np.load(d / "dagger" / "round_1.npz")
    assert rnd["obs"].shape == (800, 1, 10) and rnd["act"].shape == (800, 1, 1)
    assert np.all(np.abs(rnd["act"]) <= 1)
    meta = json.loads((d / "meta.json").read_text())
    assert [r["round"] for r in meta["dagger"]["rounds"]] == [0, 1]
    # rerunning skips the rounds on disk
    assert "round 0 (expert, loaded)" in run(args).stdout
    # PPO continues the distilled model
    run(["-m", "agents.train", "--resume", str(d), "--total-timesteps", "256", "--eval-freq", "256",
         "--eval-episodes", "1", "--n-eval-envs", "1", "--checkpoint-freq", "256",
         "--no-progress-bar"])
    meta = json.loads((d / "meta.json").read_text())
    assert meta["num_timesteps"] >= 256
    assert meta["wall_seconds_total"] >= meta["dagger"]["wall_seconds"]


def test_dagger_bad_config_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("LCEBalloonJump-v0:\n  n_envs: 2\n  learning_rat: 0.1\n")
    p = run(["-m", "agents.imitate", "--config", str(bad), "--run-dir", str(tmp_path / "x")],
            check=False)
    assert p.returncode == 2 and "learning_rat" in p.stderr


def test_start_sampler_grows_its_depth_and_keeps_default_starts():
    from agents.lib.starts import StartSampler

    states = np.arange(40, dtype=float).reshape(8, 5)
    beats = np.array([-1, 0, 0, 3, 7, 12, 30, -1])
    s = StartSampler(states, beats, max_depth=20, ramp=0.5, p_default=0.25, seed=0)
    assert s.depth == 0
    draws = [s(0) for _ in range(400)]
    starts = [d for d in draws if d is not None]
    assert 0.15 < 1 - len(starts) / 400 < 0.35  # default starts at about p_default
    assert all(d["warmup"] == 0.0 for d in starts)
    assert {tuple(d["state"]) for d in starts} == {tuple(states[1]), tuple(states[2])}
    s.progress = 0.25
    assert s.depth == 10
    draws = [d for d in (s(0) for _ in range(800)) if d is not None]
    got = [tuple(d["state"]) for d in draws]
    assert set(got) == {tuple(states[k]) for k in (1, 2, 3, 4)}  # beats <= 10, never uncaptured
    # the levels 0, 3, 7 are drawn alike (the two states of level 0 share its third)
    frac0 = sum(g in (tuple(states[1]), tuple(states[2])) for g in got) / len(got)
    assert 0.25 < frac0 < 0.42
    s.progress = 1.0
    assert s.depth == 20
    with pytest.raises(ValueError, match="no captured"):
        StartSampler(states, np.full(8, -1))
    with pytest.raises(FileNotFoundError, match="agents.curriculum"):
        StartSampler.load("no/such/pool.npz")


def test_pool_marks_the_beats_before_capture():
    from agents.curriculum import collect_pool

    pool = collect_pool("LCEBalloonJumpCycle-v0", 2, seed=20_001, candidates=16, progress=False)
    b = pool["beats_to_capture"].reshape(120, 2)
    assert pool["states"].shape == (240, 5)
    for i in range(2):
        if pool["captured"][i]:  # counts down to 0 and stays there
            first = int(np.argmax(b[:, i] == 0))
            assert b[0, i] == first and np.all(b[first:, i] == 0)
            assert np.all(np.diff(b[:first + 1, i]) == -1)
        else:
            assert np.all(b[:, i] == -1)


def test_training_with_a_curriculum_starts_from_the_pool(tmp_path):
    pytest.importorskip("stable_baselines3")
    pool = tmp_path / "pool.npz"
    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=1, vectorization_mode="vector_entry_point")
    venv.reset(seed=3)
    np.savez(pool, states=venv.core.S.copy(), beats_to_capture=np.array([0]))
    venv.close()
    d = tmp_path / "run"
    run(["-m", "agents.train", "--algo", "ppo", "--env", "LCEBalloonJumpCycle-v0", "--config",
         "configs/ppo_period1_curriculum.yaml", "--curriculum", str(pool), "--total-timesteps",
         "256", "--n-envs", "2", "--eval-freq", "256", "--eval-episodes", "1", "--n-eval-envs", "1",
         "--checkpoint-freq", "256", "--run-dir", str(d), "--no-progress-bar"])
    import yaml

    assert yaml.safe_load((d / "config.yaml").read_text())["curriculum"] == {
        "pool": str(pool), "max_depth": 60, "p_default": 0.2}
    p = run(["-m", "agents.train", "--algo", "ppo", "--curriculum", str(tmp_path / "missing.npz"),
             "--run-dir", str(tmp_path / "x")], check=False)
    assert p.returncode == 2 and "agents.curriculum" in p.stderr


def test_orbit_features_are_the_scaled_clipped_deviation():
    from lce_jump_env.control.features import ORBIT_STATE, OrbitFeatures, parse_wrappers, wrapper_transform
    from lce_jump_env.envs.env import OBS_CENTER, OBS_SCALE

    f = OrbitFeatures(scale=0.01, clip=5.0)
    x = np.array(ORBIT_STATE) + np.array([0.01, -0.02, 0.0, 1.0])
    state = np.array([x[0], x[1], x[2], 0.0, x[3], 1.0])
    obs = np.r_[(state - OBS_CENTER[:6]) / OBS_SCALE[:6], np.zeros(4)].astype(np.float32)
    out = f(obs[None])[0]
    assert out.shape == (14,) and np.array_equal(out[:10], obs)
    np.testing.assert_allclose(out[10:], [1.0, -2.0, 0.0, 5.0], atol=2e-3)  # phi clipped
    with pytest.raises(ValueError, match="scale"):
        OrbitFeatures(scale=0.0)
    with pytest.raises(ValueError, match="not known"):
        parse_wrappers(["agents.features.Nope"])
    with pytest.raises(ValueError, match="center"):
        parse_wrappers([{"agents.features.OrbitFeaturesVecEnv": {"center": [1, 2]}}])
    tf = wrapper_transform([{"agents.features.OrbitFeaturesVecEnv": {"scale": 0.01, "clip": 5.0}}])
    np.testing.assert_array_equal(tf(obs[None]), f(obs[None]))


def test_config_rejects_a_bad_vec_env_wrapper(tmp_path):
    from agents.lib.config import ConfigError, load_config

    bad = tmp_path / "c.yaml"
    bad.write_text("LCEBalloonJumpCycle-v0:\n  vec_env_wrapper: [foo.Bar]\n")
    with pytest.raises(ConfigError, match="foo.Bar"):
        load_config(bad, "ppo", "LCEBalloonJumpCycle-v0")
    cfg = load_config("configs/ppo_period1_curriculum.yaml", "ppo", "LCEBalloonJumpCycle-v0")
    assert cfg.to_block()["LCEBalloonJumpCycle-v0"]["vec_env_wrapper"] == cfg.vec_env_wrapper


def test_section_ogy_dagger_labels_are_the_controllers_actions(tmp_path):
    pytest.importorskip("stable_baselines3")
    from lce_jump_env.control.controllers import SectionOGY, section_model
    from agents.lib.starts import StartSampler
    from agents.imitate import SectionExpert, rollout_round

    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=1, vectorization_mode="vector_entry_point")
    x = section_model().x_star
    pool = tmp_path / "pool.npz"
    np.savez(pool, states=np.array([[x[0], x[1], x[2], 0.0, x[3]]]), beats_to_capture=np.array([0]))
    d = rollout_round("LCEBalloonJumpCycle-v0", {}, SectionExpert("LCEBalloonJumpCycle-v0"), None,
                      0, 2, False, starts=StartSampler.load(pool))
    ref = SectionOGY(section_model())
    acts = np.array([ref.act(o, {})[0] for o in d["obs"].reshape(-1, 10)])
    np.testing.assert_allclose(d["act"].reshape(-1), acts)
    assert d["success"].all()  # started on the orbit, the section OGY holds it
    venv.close()


def test_distance_shaping_adds_to_the_reward_only_in_training():
    pytest.importorskip("stable_baselines3")
    from lce_jump_env.control.features import OrbitFeaturesVecEnv, parse_wrappers
    from lce_jump_env.envs.vector import make_sb3_vec_env

    plain = OrbitFeaturesVecEnv(make_sb3_vec_env("LCEBalloonJumpCycle-v0", n_envs=2))
    shaped = OrbitFeaturesVecEnv(make_sb3_vec_env("LCEBalloonJumpCycle-v0", n_envs=2), w_distance=2.0)
    for v in (plain, shaped):
        v.seed(4)
    o1, o2 = plain.reset(), shaped.reset()
    np.testing.assert_array_equal(o1, o2)
    a = np.zeros((2, 1), np.float32)
    o1, r1, _, _ = plain.step(a)
    o2, r2, _, _ = shaped.step(a)
    z = o2[:, -4:]
    np.testing.assert_allclose(r2 - r1, 2.0 * np.exp(-np.linalg.norm(z, axis=1) / 2.0), rtol=1e-5)
    assert o1.shape == (2, 14)
    with pytest.raises(ValueError, match="w_distance"):
        OrbitFeaturesVecEnv(make_sb3_vec_env("LCEBalloonJumpCycle-v0", n_envs=1), w_distance=-1.0)
    assert parse_wrappers([{"agents.features.OrbitFeaturesVecEnv": {"w_distance": 1.0}}])


def test_evaluate_runs_the_planner(tmp_path):
    pytest.importorskip("matplotlib")
    p = run(["-m", "agents.evaluate", "mpc", "--env", "LCEBalloonJumpCycle-v0", "--candidates", "8",
             "--episodes", "1", "--seed", "20004", "--out", str(tmp_path)])
    assert "MPC (8 candidates)" in p.stdout and "uncontrolled" in p.stdout
    assert (tmp_path / "evaluate_time.png").is_file() and (tmp_path / "evaluate_poincare.png").is_file()
    bad = run(["-m", "agents.evaluate", "mpc", "--env", "NoSuchEnv-v0"], check=False)
    assert bad.returncode == 2 and "NoSuchEnv-v0" in bad.stderr
