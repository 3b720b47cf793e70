"""The batched envs: Gymnasium VectorEnv (autoreset modes, equivalence) and the SB3 adapter."""

from __future__ import annotations

import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import lce_jump_env  # noqa: F401  (registers the envs)
from lce_jump_env.envs.vector import LCEBalloonJumpVectorEnv, make_sb3_vec_env

ENV_ID = "LCEBalloonJump-v0"


def actions_for(n_steps: int, n_envs: int, dim: int = 1, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.2, 1.2, (n_steps, n_envs, dim)).astype(np.float32)


def assert_infos_equal(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for key in a:
        if isinstance(a[key], dict):
            assert_infos_equal(a[key], b[key])
        elif a[key].dtype == object:
            for x, y in zip(a[key], b[key]):
                if isinstance(x, np.ndarray):
                    assert x.tobytes() == y.tobytes()
                else:
                    assert x == y
        else:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_make_vec_uses_the_numba_vector_env_and_declares_its_autoreset_mode():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        venv = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, LCEBalloonJumpVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert venv.max_episode_steps == 800
    assert venv.single_action_space == gym.spaces.Box(-1, 1, (1,), np.float32)
    assert venv.observation_space.shape == (3, 10)
    obs, info = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)
    assert info["_t"].all()


def test_vector_env_with_one_env_equals_the_single_env_step_for_step():
    """Across two autoresets: NEXT_STEP on one side, reset() after the end on the other."""
    n_steps, limit = 70, 30
    venv = gym.make_vec(ENV_ID, num_envs=1, vectorization_mode="vector_entry_point",
                        max_episode_steps=limit)
    env = gym.make(ENV_ID, max_episode_steps=limit)
    acts = actions_for(n_steps, 1)
    vobs, vinfo = venv.reset(seed=11)
    obs, info = env.reset(seed=11)
    assert vobs[0].tobytes() == obs.tobytes()
    done = False
    for a in acts:
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(a)
        if done:
            obs, info = env.reset()
            rew, term, trunc = 0.0, False, False
        else:
            obs, rew, term, trunc, info = env.step(a[0])
        assert vobs[0].tobytes() == obs.tobytes()
        assert vrew[0] == rew and vterm[0] == term and vtrunc[0] == trunc
        for key, value in info.items():
            assert vinfo["_" + key][0], key
            assert vinfo[key][0] == value, key
        assert all(k[1:] in info for k in vinfo if k.startswith("_") and vinfo[k][0])
        done = term or trunc


@pytest.mark.parametrize("env_id, mode", [
    (ENV_ID, AutoresetMode.NEXT_STEP),
    (ENV_ID, AutoresetMode.SAME_STEP),
    ("LCEBalloonJumpCycle-v0", AutoresetMode.NEXT_STEP),
    ("LCEBalloonJumpDual-v0", AutoresetMode.NEXT_STEP),
    ("LCEBalloonJumpHeight-v0", AutoresetMode.SAME_STEP),
])
def test_vector_env_equals_sync_vector_env_of_single_envs(env_id, mode):
    n, limit, n_steps = 4, 15, 40
    fast = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        max_episode_steps=limit, autoreset_mode=mode)
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", max_episode_steps=limit,
                        vector_kwargs={"autoreset_mode": mode})
    fo, fi = fast.reset(seed=[3, 4, 5, 6])
    so, si = sync.reset(seed=[3, 4, 5, 6])
    assert fo.tobytes() == so.tobytes()
    assert_infos_equal(fi, si)
    dim = fast.single_action_space.shape[0]
    for a in actions_for(n_steps, n, dim=dim, seed=1):
        f = fast.step(a)
        s = sync.step(a)
        assert f[0].tobytes() == s[0].tobytes()
        for x, y in zip(f[1:4], s[1:4]):
            np.testing.assert_array_equal(x, y)
        assert_infos_equal(f[4], s[4])


def test_parallel_and_serial_batches_give_identical_results():
    kw = dict(num_envs=16, max_episode_steps=25)
    par = LCEBalloonJumpVectorEnv(parallel=True, **kw)
    ser = LCEBalloonJumpVectorEnv(parallel=False, **kw)
    par.reset(seed=0)
    ser.reset(seed=0)
    for a in actions_for(40, 16):
        p, s = par.step(a), ser.step(a)
        assert p[0].tobytes() == s[0].tobytes() and np.array_equal(p[1], s[1])


def test_next_step_autoreset_returns_the_reset_observation_with_zero_reward():
    venv = LCEBalloonJumpVectorEnv(num_envs=2, max_episode_steps=5)
    venv.reset(seed=0)
    for i in range(5):
        obs, rew, term, trunc, info = venv.step(np.zeros((2, 1)))
    assert trunc.all() and not term.any()
    assert info["t"].tolist() == [2.5, 2.5]
    obs, rew, term, trunc, info = venv.step(np.ones((2, 1)))  # ignored: this step resets
    assert rew.tolist() == [0.0, 0.0] and not (term | trunc).any()
    assert info["t"].tolist() == [0.0, 0.0] and "_reward_periodic" not in info
    assert info["intensity"].tolist() == [0.51, 0.51]  # the action was not applied
    obs, rew, term, trunc, info = venv.step(np.ones((2, 1)))
    assert info["t"].tolist() == [0.5, 0.5] and info["intensity"][0] == pytest.approx(0.56)


def test_same_step_autoreset_puts_the_final_observation_and_info_in_info():
    venv = LCEBalloonJumpVectorEnv(num_envs=3, max_episode_steps=4,
                                   autoreset_mode=AutoresetMode.SAME_STEP)
    venv.reset(seed=0)
    for _ in range(3):
        last, *_ = venv.step(np.zeros((3, 1)))
    obs, rew, term, trunc, info = venv.step(np.zeros((3, 1)))
    assert trunc.all()
    assert info["_final_obs"].all() and info["final_info"]["_t"].all()
    assert info["final_info"]["t"].tolist() == [2.0] * 3
    assert info["t"].tolist() == [0.0] * 3  # obs and info are the new episodes'
    for i in range(3):
        assert info["final_obs"][i].shape == (10,)
        assert info["final_obs"][i].tobytes() != obs[i].tobytes()
    assert "episode_n_apexes" in info["final_info"]


def test_disabled_autoreset_needs_a_masked_reset():
    venv = LCEBalloonJumpVectorEnv(num_envs=2, max_episode_steps=3,
                                   autoreset_mode=AutoresetMode.DISABLED)
    venv.reset(seed=0)
    for _ in range(3):
        venv.step(np.zeros((2, 1)))
    with pytest.raises(RuntimeError, match="reset_mask"):
        venv.step(np.zeros((2, 1)))
    obs, info = venv.reset(options={"reset_mask": np.array([True, True])})
    assert info["t"].tolist() == [0.0, 0.0]
    venv.step(np.zeros((2, 1)))
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.array([False, False])})


def test_per_env_parameters_and_setters():
    venv = LCEBalloonJumpVectorEnv(num_envs=3, params=[{"I": 0.47}, {"I": 0.51}, {"beta": 0.06}])
    venv.reset(seed=0)
    assert [p.I for p in venv.get_params()] == [0.47, 0.51, 0.51]
    assert venv.get_params()[2].beta == 0.06
    _, _, _, _, info = venv.step(np.zeros((3, 1)))
    assert info["intensity"].tolist() == [0.47, 0.51, 0.51]
    venv.set_params({"I": 0.5}, indices=[0])
    venv.reset(seed=0)
    assert venv.get_params()[0].I == 0.5
    venv.reset(seed=0, options={"params": [{"I": 0.45}, {}, {}]})
    assert [p.I for p in venv.get_params()] == [0.45, 0.51, 0.51]
    with pytest.raises(ValueError, match="3 envs"):
        LCEBalloonJumpVectorEnv(num_envs=3, params=[{}, {}])


def test_vector_observations_are_fresh_and_the_env_pickles():
    venv = LCEBalloonJumpVectorEnv(num_envs=4, max_episode_steps=50)
    o0, _ = venv.reset(seed=1)
    o1, *_ = venv.step(np.zeros((4, 1)))
    o2, *_ = venv.step(np.zeros((4, 1)))
    assert not np.shares_memory(o0, o1) and not np.shares_memory(o1, o2)
    clone = pickle.loads(pickle.dumps(venv))
    for a in actions_for(10, 4):
        x, y = venv.step(a), clone.step(a)
        assert x[0].tobytes() == y[0].tobytes() and np.array_equal(x[1], y[1])


def test_vector_env_rejects_bad_actions_and_kwargs():
    venv = LCEBalloonJumpVectorEnv(num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((2, 1)))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"envs \[1\]"):
        venv.step(np.array([[0.0], [np.nan]]))
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="num_envs"):
        LCEBalloonJumpVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        LCEBalloonJumpVectorEnv(num_envs=1, autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="unknown control"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", control="x")
    with pytest.raises(TypeError, match="contol"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", contol="x")


def test_vector_env_renders_one_frame_per_env():
    venv = LCEBalloonJumpVectorEnv(num_envs=2, render_mode="rgb_array", render_width=40,
                                   render_height=30)
    venv.reset(seed=0)
    frames = venv.render()
    assert len(frames) == 2 and all(f.shape == (30, 40, 3) and f.dtype == np.uint8 for f in frames)


# ------------------------------------------------------------------------------ SB3 adapter
def test_sb3_is_imported_lazily():
    code = ("import sys, lce_jump_env, lce_jump_env.envs.env, lce_jump_env.envs.vector; "
            "assert 'stable_baselines3' not in sys.modules; "
            "lce_jump_env.envs.vector.SB3VecEnv; assert 'stable_baselines3' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_sb3_adapter_autoresets_with_terminal_observation_and_time_limit_flag():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import VecEnv

    venv = make_sb3_vec_env(ENV_ID, n_envs=3, max_episode_steps=6)
    assert isinstance(venv, VecEnv)
    venv.seed(0)
    obs = venv.reset()
    assert obs.shape == (3, 10) and obs.dtype == np.float32
    assert venv.reset_infos[0]["t"] == 0.0
    single = [gym.make(ENV_ID, max_episode_steps=6) for _ in range(3)]
    last = [e.reset(seed=i)[0] for i, e in enumerate(single)]
    assert all(obs[i].tobytes() == last[i].tobytes() for i in range(3))
    for step in range(6):
        a = np.full((3, 1), 0.2, np.float32)
        obs, rewards, dones, infos = venv.step(a)
        ref = [e.step(a[i]) for i, e in enumerate(single)]
        assert rewards.dtype == np.float32
        np.testing.assert_allclose(rewards, [r[1] for r in ref], rtol=1e-6)
        if step < 5:
            assert not dones.any() and infos == [{}, {}, {}]
    assert dones.all()
    for i, info in enumerate(infos):
        assert info["terminal_observation"].tobytes() == ref[i][0].tobytes()
        assert info["TimeLimit.truncated"] is True
        assert "is_success" in info and "episode_mean_apex_height" in info
        assert obs[i].tobytes() != info["terminal_observation"].tobytes()  # already reset
        assert venv.reset_infos[i]["t"] == 0.0
        nxt = single[i].reset()[0]
        assert obs[i].tobytes() == nxt.tobytes()  # the reset continues each env's RNG stream


def test_sb3_adapter_attributes_methods_and_monitor():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import VecMonitor

    venv = make_sb3_vec_env("LCEBalloonJumpHeight-v0", n_envs=2, max_episode_steps=4,
                            info_keys="all")
    assert venv.get_attr("render_mode") == [None, None]
    assert venv.get_attr("params")[0].I == 0.51
    venv.env_method("set_params", {"I": 0.5}, indices=[1])
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]
    with pytest.raises(AttributeError):
        venv.get_attr("nope")
    mon = VecMonitor(venv, info_keywords=("episode_mean_apex_height",))
    mon.reset()
    assert venv.get_attr("params")[1].I == 0.5
    for _ in range(4):
        _, _, dones, infos = mon.step(np.zeros((2, 1), np.float32))
    assert dones.all() and all("episode" in i for i in infos)
    assert "reward_height" in infos[0] and "t" in infos[0]
    assert venv.env_method("episode_metrics")[0]["n_apexes"] == 0  # already reset
    clone = pickle.loads(pickle.dumps(venv))
    a = np.full((2, 1), 0.3, np.float32)
    assert clone.step(a)[0].tobytes() == venv.step(a)[0].tobytes()


def test_sb3_ppo_trains_a_few_hundred_steps_on_the_adapter_with_monitor_normalize_and_eval(
        tmp_path):
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = VecNormalize(VecMonitor(make_sb3_vec_env(ENV_ID, n_envs=4, max_episode_steps=50)))
    eval_env = VecNormalize(VecMonitor(make_sb3_vec_env(ENV_ID, n_envs=1, max_episode_steps=50)),
                            training=False, norm_reward=False)
    callback = EvalCallback(eval_env, eval_freq=64, n_eval_episodes=2, log_path=str(tmp_path),
                            verbose=0)
    model = sb3.PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0,
                    device="cpu", policy_kwargs={"net_arch": [16]})
    model.learn(512, callback=callback)
    assert model.num_timesteps >= 512
    assert len(model.ep_info_buffer) >= 4  # VecMonitor saw the episodes end
    assert len(callback.evaluations_results) == 2 and np.isfinite(callback.last_mean_reward)
    assert len(callback.evaluations_successes) == 2  # is_success reached the callback
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (4, 1)


def test_episode_k01_adds_the_zero_one_test_to_the_final_info():
    venv = LCEBalloonJumpVectorEnv(num_envs=2, max_episode_steps=800, episode_k01=True)
    venv.reset(seed=0)
    for _ in range(800):
        _, _, _, trunc, info = venv.step(np.zeros((2, 1)))
        if not trunc.any():
            assert "episode_K" not in info
    assert trunc.all() and info["_episode_K"].all()
    assert np.all(info["episode_K"] > 0.5)  # I = 0.51: chaotic jumping, K near 1
