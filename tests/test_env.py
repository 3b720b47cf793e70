"""The single env: Gymnasium and SB3 contracts, determinism, errors, rewards, rendering."""

from __future__ import annotations

import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env  # noqa: F401  (registers the envs)
from lce_jump_env import physics as ph
from lce_jump_env.envs.env import OBS_CENTER, OBS_SCALE, LCEBalloonJumpEnv
from lce_jump_env.envs.tasks import reference_return_reward


def rollout(env, seed: int, n: int, action_seed: int = 0):
    rng = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    for _ in range(n):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        out.append(env.step(a))
    return out


def test_make_without_importing_the_package_first():
    code = ("import sys, gymnasium as gym; env = gym.make('lce_jump_env:LCEBalloonJump-v0'); "
            "assert type(env.unwrapped).__name__ == 'LCEBalloonJumpEnv'; "
            "assert env.spec.max_episode_steps == 800; "
            "assert 'stable_baselines3' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("env_id", ["LCEBalloonJump-v0", "LCEBalloonJumpDual-v0",
                                    "LCEBalloonJumpCycle-v0"])
def test_gymnasium_check_env_passes_without_warnings(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, render_mode="rgb_array", render_width=64, render_height=64)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


@pytest.mark.parametrize("env_id", ["LCEBalloonJump-v0", "LCEBalloonJumpDual-v0"])
def test_sb3_check_env_passes_without_warnings(env_id):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(gym.make(env_id).unwrapped, warn=True)


def test_spaces_are_float32_boxes_with_finite_bounds():
    env = LCEBalloonJumpEnv(control="both", task="periodic", task_kwargs={"period": 3})
    assert env.action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
    assert env.observation_space.dtype == np.float32
    assert env.observation_space.shape == (6 + 6,)
    assert np.all(np.isfinite(env.observation_space.low))
    assert np.all(np.isfinite(env.observation_space.high))


def test_same_seed_gives_the_same_episode_bit_for_bit():
    a = rollout(gym.make("LCEBalloonJump-v0"), seed=7, n=300)
    b = rollout(gym.make("LCEBalloonJump-v0"), seed=7, n=300)
    for (oa, ra, ta, ua, ia), (ob, rb, tb, ub, ib) in zip(a, b):
        assert oa.tobytes() == ob.tobytes() and ra == rb and ta == tb and ua == ub
        assert ia == ib
    c = rollout(gym.make("LCEBalloonJump-v0"), seed=8, n=10)
    assert a[0][0].tobytes() != c[0][0].tobytes()


def test_reseeding_the_same_env_repeats_the_episode():
    env = gym.make("LCEBalloonJump-v0")
    a = rollout(env, seed=3, n=50)
    b = rollout(env, seed=3, n=50)
    assert all(x[0].tobytes() == y[0].tobytes() for x, y in zip(a, b))


def test_observations_are_fresh_arrays_never_shared():
    env = gym.make("LCEBalloonJump-v0")
    obs0, _ = env.reset(seed=0)
    keep = obs0.copy()
    obs1, *_ = env.step(np.zeros(1, np.float32))
    obs2, *_ = env.step(np.zeros(1, np.float32))
    assert not np.shares_memory(obs0, obs1) and not np.shares_memory(obs1, obs2)
    assert obs1.tobytes() != obs2.tobytes()
    assert np.array_equal(obs0, keep)  # stepping did not overwrite an earlier observation
    obs2[:] = 99.0
    obs3, *_ = env.step(np.zeros(1, np.float32))
    assert np.all(obs3 < 10)


def test_env_pickles_mid_episode_and_continues_identically():
    env = gym.make("LCEBalloonJump-v0")
    env.reset(seed=5)
    for _ in range(20):
        env.step(np.array([0.4], np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(50):
        a = np.array([-0.3], np.float32)
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = clone.step(a)
        assert o1.tobytes() == o2.tobytes() and r1 == r2


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        ({"contol": "intensity"}, TypeError, "contol"),
        ({"control": "laser"}, ValueError, "unknown control"),
        ({"decision": "sometimes"}, ValueError, "unknown decision"),
        ({"task": "fly"}, ValueError, "unknown task"),
        ({"task_kwargs": {"period": -1}}, ValueError, "period"),
        ({"control_dt": 0.0}, ValueError, "control_dt"),
        ({"control_dt": float("inf")}, ValueError, "control_dt"),
        ({"params": {"I": -1.0}}, ValueError, "BalloonParams.I"),
        ({"params": {"Q": 1.0}}, TypeError, "unknown BalloonParams"),
        ({"param_ranges": {"I": (0.6, 0.5)}}, ValueError, "low <= high"),
        ({"param_ranges": {"X": (0, 1)}}, ValueError, "unknown parameter"),
        ({"intensity_band": 0.6}, ValueError, "negative"),
        ({"control": "painting_radius", "radius_band": 2.0}, ValueError, "painting radius"),
        ({"init_noise": -0.1}, ValueError, "init_noise"),
        ({"n_obs_apexes": 0}, ValueError, "n_obs_apexes"),
        ({"render_mode": "human"}, ValueError, "render_mode"),
    ],
)
def test_bad_kwargs_raise_clear_errors(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        LCEBalloonJumpEnv(**kwargs)


def test_bad_actions_raise_and_out_of_range_actions_are_clipped():
    env = LCEBalloonJumpEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.step([0.0])
    env.reset(seed=0)
    for bad in ([np.nan], [np.inf], [-np.inf]):
        with pytest.raises(ValueError, match="finite"):
            env.step(np.array(bad, np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2, np.float32))
    a, b = LCEBalloonJumpEnv(), LCEBalloonJumpEnv()
    a.reset(seed=1)
    b.reset(seed=1)
    oa, ra, *_, ia = a.step(np.array([7.0], np.float32))
    ob, rb, *_, ib = b.step(np.array([1.0], np.float32))
    assert oa.tobytes() == ob.tobytes() and ra == rb
    assert ia["intensity"] == pytest.approx(0.51 + 0.05)


@pytest.mark.parametrize("task", ["periodic", "chaotic", "height", "target_height"])
def test_reward_is_the_sum_of_its_named_terms_in_info(task):
    env = LCEBalloonJumpEnv(task=task, warmup=60.0)
    names = env.settings.task.term_names
    env.reset(seed=0)
    saw_apex = False
    for _ in range(40):
        _, reward, _, _, info = env.step(np.array([0.5], np.float32))
        for key in ("t", "n_apexes", "in_contact", "lit", "intensity", "painting_radius",
                    "episode_mean_apex_height", "episode_n_apexes", "episode_period", *names):
            assert key in info
        assert reward == pytest.approx(info[names[0]] + info[names[1]] + info[names[2]])
        assert ("is_success" in info) == (task != "height")
        if info["n_apexes"]:
            saw_apex = True
            assert info["apex_height"] > 0
        else:
            assert "apex_height" not in info and info[names[0]] == 0.0
    assert saw_apex


@pytest.mark.parametrize("task", ["periodic", "chaotic", "target_height", "height"])
def test_step_reward_equals_the_reference_formula(task):
    env = LCEBalloonJumpEnv(task=task, task_kwargs=None, warmup=60.0)
    t = env.settings.task
    env.reset(seed=2)
    hist = list(env.unwrapped._core.apex_history(0, episode_only=False))
    dt = env.settings.decision.control_dt
    checked = 0
    for _ in range(200):
        _, reward, _, _, info = env.step(np.array([0.2], np.float32))
        assert info["reward_ctrl"] == pytest.approx(-t.w_ctrl * 0.04 * dt)
        if info["n_apexes"] == 1:
            hist.append(info["apex_height"])
            r_ref, e_ref, _ = reference_return_reward(t, np.array(hist))
            assert info[t.main_term] == pytest.approx(r_ref, rel=1e-12, abs=1e-15)
            checked += 1
        elif info["n_apexes"] > 1:
            pytest.skip("two apexes in one step (not expected at control_dt = 0.5)")
    assert checked > 10


def test_light_term_is_intensity_times_time_lit():
    env = LCEBalloonJumpEnv(task="height", warmup=60.0)
    env.reset(seed=0)
    total_lit = 0.0
    for _ in range(100):
        _, _, _, _, info = env.step(np.array([0.0], np.float32))
        tau = -info["reward_light"] / (1.0 * info["intensity"])
        assert -1e-12 <= tau <= env.settings.decision.control_dt + 1e-12
        total_lit += tau
    # the coating is open for a sizeable part of each beating cycle, not always
    assert 0.1 * 50 < total_lit < 0.9 * 50


def test_reset_options_set_state_and_params_exactly():
    env = LCEBalloonJumpEnv()
    state = [2.0, 0.1, 1.1, 0.05, 0.02]
    obs, info = env.reset(seed=0, options={"state": state, "warmup": 0,
                                           "params": {"I": 0.48, "R_p": 1.18}})
    np.testing.assert_allclose(env.state, state)
    np.testing.assert_allclose(obs[:5], (np.array(state) - OBS_CENTER[:5]) / OBS_SCALE[:5],
                               rtol=1e-6)
    assert env.params.I == 0.48 and env.params.R_p == 1.18
    assert info["t"] == 0.0 and info["intensity"] == 0.48
    _, _, _, _, info = env.step(np.array([0.0], np.float32))
    assert info["intensity"] == 0.48
    env.reset(seed=0)
    assert env.params.I == 0.51  # options hold for one episode only
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"stat": state})
    with pytest.raises(ValueError, match="phi"):
        env.reset(options={"state": [2.0, 0.0, 1.0, 0.0, 1.5]})


def test_domain_randomisation_draws_parameters_in_range_from_np_random():
    env = LCEBalloonJumpEnv(param_ranges={"I": (0.49, 0.53), "beta": (0.04, 0.06)}, warmup=10.0)
    seen = []
    for seed in range(5):
        env.reset(seed=seed)
        p = env.params
        assert 0.49 <= p.I <= 0.53 and 0.04 <= p.beta <= 0.06
        seen.append((p.I, p.beta))
    assert len(set(seen)) == 5
    env.reset(seed=0)
    assert (env.params.I, env.params.beta) == seen[0]
    env.set_params({"C0": 0.39})
    env.reset(seed=0)
    assert env.params.C0 == 0.39


def test_cycle_decision_holds_the_action_for_one_beating_cycle():
    env = gym.make("LCEBalloonJumpCycle-v0")
    env.reset(seed=0)
    t_prev = 0.0
    for _ in range(20):
        _, _, _, _, info = env.step(env.action_space.sample())
        assert 2.8 < info["t"] - t_prev < 4.2  # one beating cycle, about 3.4
        t_prev = info["t"]
        s = env.unwrapped.state
        assert abs(s[3]) < 1e-6  # stopped at a maximum of r: rdot = 0
    assert env.spec.max_episode_steps == 120


def test_painting_radius_control_moves_the_coating_and_the_light_flag_follows():
    env = LCEBalloonJumpEnv(control="painting_radius")
    env.reset(seed=0)
    for a in (1.0, -1.0, 0.3):
        obs, _, _, _, info = env.step(np.array([a], np.float32))
        assert info["painting_radius"] == pytest.approx(1.2 + 0.05 * a)
        assert info["intensity"] == 0.51
        r = env.state[2]
        if abs(r - info["painting_radius"]) > 1e-9:
            assert info["lit"] == (r > info["painting_radius"])
        assert obs[5] == float(info["lit"])


def test_numerical_failure_terminates_with_a_flag_and_a_finite_observation():
    env = LCEBalloonJumpEnv(params={"C0": 0.99, "I": 50.0}, warmup=0.0)
    env.reset(seed=0)
    for _ in range(100):
        obs, reward, terminated, truncated, info = env.step(np.array([1.0], np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        if terminated:
            break
    assert terminated and not truncated
    assert info["sim_failed"] is True and info["sim_status"] in ph.STATUS_NAMES
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.0], np.float32))


def test_final_info_carries_the_episode_metrics():
    from lce_jump_env.analysis import detect_period

    env = gym.make("LCEBalloonJump-v0", max_episode_steps=120)
    env.reset(seed=4)
    heights = []
    for _ in range(120):
        _, _, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        if info["n_apexes"]:
            heights.append(info["apex_height"])
    assert truncated and not terminated
    assert info["episode_n_apexes"] == len(heights) > 10
    assert info["episode_mean_apex_height"] == pytest.approx(np.mean(heights))
    assert info["episode_period"] == (detect_period(heights, max_period=16, rtol=0, atol=0.05) or 0)
    m = env.unwrapped.episode_metrics()
    assert m["n_apexes"] == len(heights) and m["mean_apex_height"] == pytest.approx(np.mean(heights))
    np.testing.assert_array_equal(env.unwrapped.apex_history(), heights[-96:])


def test_rgb_array_frames_have_the_right_shape_and_show_the_state():
    env = gym.make("LCEBalloonJump-v0", render_mode="rgb_array", render_width=120,
                   render_height=90)
    env.reset(seed=0)
    frames, lit = [], []
    for _ in range(12):
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
        frames.append(env.render())
        lit.append(info["lit"])
    for f in frames:
        assert f.shape == (90, 120, 3) and f.dtype == np.uint8
    assert len({f.tobytes() for f in frames}) == len(frames)  # the balloon moves
    assert any(lit) and not all(lit)
    orange = [((f[..., 0] > 230) & (f[..., 2] < 80)).sum() for f in frames]
    assert all((o > 0) == flag for o, flag in zip(orange, lit))  # open coating shows the LCE


def test_render_without_mode_warns_and_returns_none():
    env = LCEBalloonJumpEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_human_mode_comes_through_human_rendering():
    pytest.importorskip("pygame")
    env = gym.make("LCEBalloonJump-v0", render_mode="human")
    assert isinstance(env, gym.wrappers.HumanRendering)


def test_record_video_writes_a_video(tmp_path):
    pytest.importorskip("moviepy")
    env = gym.make("LCEBalloonJump-v0", render_mode="rgb_array", max_episode_steps=30,
                   render_width=64, render_height=64)
    env = gym.wrappers.RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda e: True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        done = terminated or truncated
    env.close()
    assert list((tmp_path / "videos").glob("*.mp4"))


def test_apex_decision_holds_the_action_until_the_next_apex():
    """``decision="apex"``: every step ends at the next apex of a jump (in flight, ydot = 0,
    the apex the info reports), one apex per step, and the episode starts at one."""
    env = gym.make("LCEBalloonJumpCycle-v0", decision="apex")
    obs, info = env.reset(seed=3)
    s = env.unwrapped.state
    assert abs(s[1]) < 1e-6 and s[0] > s[2]  # at an apex: ydot = 0, the balloon in flight
    rng = np.random.default_rng(0)
    t_prev, n_prev = 0.0, 0
    for _ in range(30):
        obs, _, _, _, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        s = env.unwrapped.state
        assert abs(s[1]) < 1e-6 and s[0] > s[2]
        assert obs[1] == pytest.approx(0.0, abs=1e-6)
        assert info["apex_height"] == pytest.approx(s[0], abs=1e-9)
        assert info["episode_n_apexes"] == n_prev + 1  # exactly one apex per decision
        assert 0.5 < info["t"] - t_prev < 20.0
        t_prev, n_prev = info["t"], info["episode_n_apexes"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        from gymnasium.utils.env_checker import check_env

        check_env(gym.make("LCEBalloonJumpCycle-v0", decision="apex").unwrapped)


def test_apex_decision_lasts_max_cycle_time_when_no_apex_comes():
    """Dropped from y = 4 at rest, the balloon falls for longer than three decisions of
    ``max_cycle_time`` = 0.2: each lasts exactly that, without an apex."""
    env = LCEBalloonJumpEnv(decision="apex", max_cycle_time=0.2, warmup=0.0)
    env.reset(seed=0, options={"state": [4.0, 0.0, 1.0, 0.0, 0.0]})
    t_prev, v_prev = 0.0, env.state[1]  # episode time; the reset already waited 0.2
    for _ in range(3):
        _, _, term, _, info = env.step(np.array([0.0], np.float32))
        assert not term and "apex_height" not in info
        assert info["t"] - t_prev == pytest.approx(0.2, abs=1e-9)
        assert env.state[1] < v_prev < 0.0 + 1e-12  # still falling, faster
        t_prev, v_prev = info["t"], env.state[1]


def test_a_balloon_whose_beating_died_is_no_periodic_success():
    """At I = 0.1 the beating dies and the balloon hops on the elastic substrate with equal
    tiny apexes, which repeat within the tolerance: the periodic task's returns then count only
    while a light switch came within ``max_cycle_time``, so ``is_success`` stays False. The
    same check passes a beating period-1 orbit (the env of the hold step, held by the LQR)."""
    env = LCEBalloonJumpEnv(params={"I": 0.1}, warmup=200.0)
    env.reset(seed=0)
    errs, succ = [], []
    for _ in range(200):
        _, _, _, _, info = env.step(np.array([0.0], np.float32))
        if "return_error" in info:
            errs.append(info["return_error"])
        succ.append(info["is_success"])
        assert not info["lit"]
    assert len(errs) > 20 and max(errs[-15:]) < 0.05  # the rest "returns" repeat ...
    assert not any(succ)  # ... and are no success
