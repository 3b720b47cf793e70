"""The env options in the period-1 orbit's own coordinates (:mod:`lce_jump_env.envs.orbit`):
``obs_mode="orbit"`` and the periodic task's ``dense`` reward, in the single env, the vector env
and the SB3 adapter alike; off by default."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env  # noqa: F401  (registers the envs)
from lce_jump_env.envs.core import EnvSettings
from lce_jump_env.envs.orbit import ORBITS, orbit_cost, orbit_observation
from lce_jump_env.envs.tasks import PeriodicTask, make_task
from lce_jump_env.envs.vector import make_sb3_vec_env

HOLD = "LCEBalloonJumpHold-v0"
ORBIT = {"obs_mode": "orbit", "task_kwargs": {"dense": 1.0}}


def _actions(n: int, steps: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-0.3, 0.3, (steps, n, 1)).astype(np.float32)


@pytest.mark.parametrize("env_id,decision", [("LCEBalloonJumpCycle-v0", "cycle"),
                                             ("LCEBalloonJumpApex-v0", "apex")])
def test_the_orbit_numbers_are_what_their_generator_computes(env_id, decision):
    from lce_jump_env.control.lookahead import lqr_cost

    c, m = lqr_cost(env_id), ORBITS[decision]
    assert tuple(c["section_columns"]) == m.cols
    np.testing.assert_allclose(m.x_star, c["x_star"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.K, c["K"], rtol=1e-9)
    np.testing.assert_allclose(m.P, c["P"], rtol=1e-9)
    assert m.rho == pytest.approx(c["rho"], rel=1e-9)


def test_the_options_are_off_by_default():
    s = EnvSettings.from_kwargs(**gym.spec(HOLD).kwargs)
    assert s.decision.obs_mode == "state" and s.orbit is None and s.dense == 0.0
    assert "dense" not in PeriodicTask().to_dict()
    assert make_task("periodic", {"dense": 2.0}).to_dict()["dense"] == 2.0
    env = gym.make(HOLD)
    assert env.observation_space.shape == (10,)


def test_the_orbit_observation_is_built_from_the_sensed_observation():
    """The orbit env's observation is the transform of the state observation of a twin env
    (same seed, same actions), under sensor noise too: nothing but what the sensor read."""
    for extra in ({}, {"obs_noise": 1e-3}):
        env = gym.make(HOLD, obs_mode="orbit", **extra)
        twin = gym.make(HOLD, **extra)
        assert env.observation_space.shape == (5,)
        o, _ = env.reset(seed=7)
        t, _ = twin.reset(seed=7)
        model = env.unwrapped.settings.orbit
        np.testing.assert_array_equal(o, orbit_observation(t[None], model)[0])
        for a in _actions(1, 6)[:, 0]:
            o, r, *_ = env.step(a)
            t, rt, *_ = twin.step(a)
            np.testing.assert_array_equal(o, orbit_observation(t[None], model)[0])
            assert r == rt  # the observation mode changes no reward
            assert env.observation_space.contains(o)
    # the deviation is in the section's deviation scales, magnified 100 times, and the last
    # column is the section LQR's action, both on the state the observation shows
    # "orbit_state": the same five, then the state observation itself
    env = gym.make(HOLD, obs_mode="orbit_state", obs_noise=1e-3)
    twin = gym.make(HOLD, obs_mode="orbit", obs_noise=1e-3)
    plain = gym.make(HOLD, obs_noise=1e-3)
    assert env.observation_space.shape == (15,)
    for e in (env, twin, plain):
        e.reset(seed=11)
    for a in _actions(1, 3)[:, 0]:
        o = env.step(a)[0]
        np.testing.assert_array_equal(o, np.r_[twin.step(a)[0], plain.step(a)[0]])
    env = gym.make(HOLD, obs_mode="orbit")
    o, _ = env.reset(seed=3)
    m = env.unwrapped.settings.orbit
    x = env.unwrapped.state[list(m.cols)]
    np.testing.assert_allclose(o[:4], (x - m.x_star) / (m.weights * 1e-2), atol=1e-4)
    assert o[4] == pytest.approx(-(x - m.x_star) @ m.K, abs=1e-4)


def test_the_dense_reward_is_the_scaled_cost_to_go_of_the_state_reached():
    env = gym.make(HOLD, task_kwargs={"dense": 2.0, "w_main": 1.5})
    twin = gym.make(HOLD, task_kwargs={"w_main": 1.5})
    env.reset(seed=5)
    twin.reset(seed=5)
    m = ORBITS["cycle"]
    total = 0.0
    for a in _actions(1, 12)[:, 0]:
        _, r, _, _, info = env.step(a)
        _, rt, _, _, it = twin.step(a)
        q = orbit_cost(env.unwrapped.state[None], m)[0]
        assert info["reward_periodic"] == pytest.approx(1.5 * np.exp(-q / 2.0), rel=1e-12)
        assert r == pytest.approx(info["reward_periodic"] + info["reward_ctrl"]
                                  + info["reward_light"], rel=1e-12)
        assert info["reward_ctrl"] == it["reward_ctrl"]  # the plant, the other terms and
        assert info["is_success"] == it["is_success"]    # is_success are the task's
        assert info["apex_height"] == it["apex_height"]
        total += r
    assert env.unwrapped.episode_metrics()["sum_reward"] == pytest.approx(total, rel=1e-12)


@pytest.mark.parametrize("env_id", [HOLD, "LCEBalloonJumpApexHold-v0"])
def test_single_vector_and_sb3_adapter_agree(env_id):
    n, steps = 3, 8
    kw = dict(ORBIT, action_levels=21, max_episode_steps=5)  # autoresets in the run
    acts = np.random.default_rng(1).integers(0, 21, (steps, n))
    single = [gym.make(env_id, **kw) for _ in range(n)]
    so = np.stack([e.reset(seed=40 + i)[0] for i, e in enumerate(single)])
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    vo, _ = venv.reset(seed=40)
    sb3 = make_sb3_vec_env(env_id, n_envs=n, **kw)
    sb3.seed(40)
    bo = sb3.reset()
    np.testing.assert_array_equal(so, vo)
    np.testing.assert_array_equal(so, bo)
    assert venv.single_observation_space.shape == (5,) == sb3.observation_space.shape
    s_done = np.zeros(n, bool)
    for a in acts:
        srew = np.zeros(n)
        for i, e in enumerate(single):
            if s_done[i]:  # the vector env's NEXT_STEP autoreset
                so[i] = e.reset()[0]
                s_done[i] = False
                continue
            so[i], srew[i], te, tr, _ = e.step(int(a[i]))
            s_done[i] = te or tr
        vo, vrew, *_ = venv.step(a)
        np.testing.assert_array_equal(so, vo)
        np.testing.assert_allclose(srew, vrew, rtol=0, atol=0)
    # the SB3 adapter (same-step resets): the terminal observation is the orbit's too
    sb3.seed(40)
    sb3.reset()
    single = [gym.make(env_id, **kw) for _ in range(n)]
    for i, e in enumerate(single):
        e.reset(seed=40 + i)
    for a in acts:
        bo, brew, done, infos = sb3.step(a)
        for i, e in enumerate(single):
            o, r, te, tr, _ = e.step(int(a[i]))
            assert brew[i] == np.float32(r)
            if te or tr:
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                o = e.reset()[0]
            np.testing.assert_array_equal(bo[i], o)


@pytest.mark.parametrize("kw,match", [
    ({"obs_mode": "pixels"}, "unknown obs_mode"),
    ({"obs_mode": "orbit", "decision": "fixed"}, "decision='cycle' or 'apex'"),
    ({"task_kwargs": {"dense": 1.0}, "decision": "fixed"}, "decision='cycle' or 'apex'"),
    ({"task_kwargs": {"dense": 1.0, "period": 2}}, "needs period = 1"),
    ({"task_kwargs": {"dense": 1.0, "w_target": 1.0}}, "w_target = 0"),
    ({"task_kwargs": {"dense": -1.0}}, "dense"),
    ({"obs_mode": "orbit", "params": {"I": 0.5}}, "nominal plant"),
    ({"obs_mode": "orbit", "param_ranges": {"I": (0.5, 0.52)}}, "nominal plant"),
    ({"obs_mode": "orbit", "intensity_band": 0.04}, "band 0.05"),
    ({"obs_mode": "orbit", "control": "painting_radius"}, "intensity"),
])
def test_bad_settings_are_refused_by_name(kw, match):
    with pytest.raises(ValueError, match=match):
        gym.make(HOLD, **kw)


def test_the_orbit_plant_keeps_its_nominal_parameters():
    env = gym.make(HOLD, obs_mode="orbit")
    with pytest.raises(ValueError, match="nominal"):
        env.unwrapped.set_params({"I": 0.5})
    venv = make_sb3_vec_env(HOLD, n_envs=2, obs_mode="orbit")
    with pytest.raises(ValueError, match="nominal"):
        venv.env_method("set_params", {"I": 0.5})
    ok = gym.make(HOLD, obs_mode="orbit", param_jitter=0.02, obs_noise=1e-3)  # conditions: fine
    assert ok.reset(seed=0)[0].shape == (5,)


def test_a_shipped_orbit_policy_computes_its_observation_from_the_env_s_own():
    """``load_policy`` of a model trained with ``obs_mode="orbit"`` (and the dense reward) runs
    on the registered env: it acts as SB3's own predict does on the orbit env's observations."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from lce_jump_env.control.policies import MODELS, load_policy

    d = MODELS / "ppo_orbit_hold"
    pol = load_policy(d)
    assert (pol.env_id, pol.env_kwargs) == (HOLD, {})  # the benchmark's hold case, as is
    model = PPO.load(d / "model.zip", device="cpu")
    env, orbit_env = gym.make(HOLD), gym.make(HOLD, obs_mode="orbit")
    obs, _ = env.reset(seed=2)
    oo, _ = orbit_env.reset(seed=2)
    O, OO = [], []
    for _ in range(20):
        O.append(obs)
        OO.append(oo)
        a = pol.forward(obs[None])[0].astype(np.float32)
        obs = env.step(a)[0]
        oo = orbit_env.step(a)[0]
    ref, _ = model.predict(np.array(OO), deterministic=True)
    np.testing.assert_allclose(pol.forward(np.array(O)), np.clip(ref, -1, 1), atol=1e-5)


def test_an_orbit_policy_is_handed_the_state_observation():
    """It makes the orbit's coordinates itself: an env that already shows them is refused."""
    from lce_jump_env.control.policies import check_env, load_policy

    pol = load_policy("ppo_orbit_hold")
    check_env(pol, gym.make(HOLD, obs_noise=1e-3))
    with pytest.raises(ValueError, match="obs_mode"):
        check_env(pol, gym.make(HOLD, obs_mode="orbit"))
