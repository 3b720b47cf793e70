"""The sensor model: every channel a sensor measures is noised under ``obs_noise`` (the state
and the apex heights), the coating flag and the event instants stay exact by design (the latter
late by ``event_jitter`` on request), and a policy is handed no ground truth in ``info``."""

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env  # noqa: F401
from lce_jump_env.envs.vector import make_sb3_vec_env
from lce_jump_env.plant import OBS_CENTER, OBS_SCALE

APEX = "LCEBalloonJumpCycle-v0"
N_OBS = 6  # the state columns (y, ydot, r, rdot, phi) and the coating flag come first


def _single_run(env_id, steps, seed=7, **kw):
    env = gym.make(env_id, **kw)
    o, _ = env.reset(seed=seed)
    obs = [o]
    for k in range(steps):
        o, *_ = env.step(np.array([0.4 * np.sin(k)], np.float32))
        obs.append(o)
    return np.array(obs), env.unwrapped


def test_every_measured_column_is_noised_and_the_plant_is_not():
    """Same seed, noise on and off: every state column and every filled apex-height column
    differs at every step (the apex heights come from the height sensor); the coating flag and
    the true state are the same."""
    clean, ec = _single_run(APEX, 30, decision="apex")
    noisy, en = _single_run(APEX, 30, decision="apex", obs_noise=1e-3)
    np.testing.assert_array_equal(ec.core.S, en.core.S)
    np.testing.assert_array_equal(ec.apex_history(), en.apex_history())
    filled = clean[:, N_OBS:] != 0.0  # history slots not yet filled read 0
    assert filled[5:].all()
    d = noisy - clean
    assert (d[:, :5] != 0).all()
    assert (d[:, N_OBS:][filled] != 0).all()
    np.testing.assert_array_equal(d[:, 5], 0.0)  # the coating flag: a photodiode's switch
    # the size: obs_noise observation scales on the state and on the apex heights alike
    assert 0.7e-3 < d[:, :5].std() < 1.3e-3
    assert 0.7e-3 < d[:, N_OBS:][filled].std() < 1.3e-3


def test_each_apex_is_read_once():
    """The apex columns are a record of readings: the reading of an apex moves down the
    columns unchanged (one apex per decision at the apex), it is not read anew."""
    noisy, env = _single_run(APEX, 12, decision="apex", obs_noise=1e-3)
    np.testing.assert_array_equal(noisy[1:, N_OBS + 1:], noisy[:-1, N_OBS:-1])
    # the planner's view of the record: what the sensor read, in physical units
    h = env.core.sensed_apexes([0])[0]
    assert h == pytest.approx(float(noisy[-1, N_OBS]) * OBS_SCALE[6] + OBS_CENTER[6], abs=1e-5)
    assert h != env.apex_history()[-1]
    snap = env.core.snapshot(sensed=True)
    assert not np.array_equal(snap["HIST"], env.core.snapshot()["HIST"])


def test_without_noise_the_sensed_apex_is_the_truth():
    env = gym.make(APEX, decision="apex").unwrapped
    env.reset(seed=3)
    for _ in range(4):
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
        assert env.core.sensed_apexes([0])[0] == info["apex_height"]


@pytest.mark.parametrize("kw", [{"obs_noise": 1e-3, "decision": "apex"},
                                {"obs_noise": 1e-3, "event_jitter": 0.05}])
def test_the_sensor_is_the_same_in_the_single_the_vector_and_the_sb3_env(kw):
    seeds = [11, 12]
    single = [_single_run(APEX, 8, seed=s, **kw)[0] for s in seeds]
    v = gym.make_vec(APEX, num_envs=2, vectorization_mode="vector_entry_point", **kw)
    o, _ = v.reset(seed=seeds[0])
    vec = [o]
    sb = make_sb3_vec_env(APEX, n_envs=2, **kw)
    sb.seed(seeds[0])
    sbo = [sb.reset()]
    for k in range(8):
        a = np.full((2, 1), 0.4 * np.sin(k), np.float32)
        vec.append(v.step(a)[0])
        sbo.append(sb.step(a)[0])
    vec, sbo = np.array(vec), np.array(sbo)
    for i in range(2):
        np.testing.assert_array_equal(vec[:, i], single[i])
        np.testing.assert_array_equal(sbo[:, i], single[i])


# ---------------------------------------------------------------------------- event_jitter
def test_event_jitter_takes_each_decision_a_little_after_its_event():
    """At r max the exact decision has rdot = 0; a late one has rdot < 0 (r falls), by no more
    than the jitter allows; the episode's clock includes the delays; reproducible by seed."""
    exact, _ = _single_run(APEX, 20)
    late, env = _single_run(APEX, 20, event_jitter=0.05)
    late2, _ = _single_run(APEX, 20, event_jitter=0.05)
    np.testing.assert_array_equal(late, late2)
    rdot = late[1:, 3] * OBS_SCALE[3]
    assert np.abs(exact[1:, 3]).max() < 1e-6
    assert (rdot < 0).all()
    # r'' at r max is about -2 (the radius swings 0.3 in 1.7 time units): 0.05 late, rdot >= -0.2
    assert rdot.min() > -0.2
    assert np.unique(np.round(rdot, 6)).size == rdot.size  # a new delay each decision
    assert env.core.S[0, 3] == pytest.approx(late[-1, 3] * OBS_SCALE[3], abs=1e-6)


def test_event_jitter_at_the_apex_is_late_too():
    late, _ = _single_run(APEX, 10, decision="apex", event_jitter=0.05)
    ydot = late[1:, 1] * OBS_SCALE[1]
    assert (ydot < 0).all() and ydot.min() > -0.05  # falling after the apex, g = 0.8


def test_event_jitter_needs_event_decisions():
    with pytest.raises(ValueError, match="event_jitter.*decision='cycle' or 'apex'"):
        gym.make("LCEBalloonJump-v0", event_jitter=0.05)
    with pytest.raises(ValueError, match="event_jitter must be <= 0.5"):
        gym.make(APEX, event_jitter=2.0)


# ---------------------------------------------------------------------------- the benchmark
def test_a_policy_is_handed_no_ground_truth():
    """The benchmark hands a policy the time, the apexes of the step, the coating flag and the
    sensed apex height only; the classical apex readers get the noised height."""
    from agents.lib.episodes import run_episodes, run_single
    from lce_jump_env.control.controllers import POLICY_INFO_KEYS
    from lce_jump_env.control.policies import ControllerPolicy

    seen = []

    class Spy:
        def reset(self, seed=None):
            pass

        def act(self, obs, info):
            seen.append((obs.copy(), dict(info)))
            return np.zeros(1)

    pol = ControllerPolicy("spy", APEX, {"decision": "apex"}, Spy)
    run_episodes(pol, [5], steps=6, env_kwargs={"obs_noise": 1e-3})
    batch = list(seen)
    seen.clear()
    run_single(pol, [5], steps=6, env_kwargs={"obs_noise": 1e-3})
    assert len(batch) == len(seen) == 6
    for (o, i), (o1, i1) in zip(batch, seen):
        np.testing.assert_array_equal(o, o1)
        assert i == i1
        assert set(i) <= set(POLICY_INFO_KEYS) | {"apex_height"}
    infos = [i for _, i in batch[1:]]
    assert all("apex_height" in i for i in infos)
    # the sensed height: the newest apex column of the observation, not the true apex
    for (o, _), i in zip(batch[1:], infos):
        assert i["apex_height"] == pytest.approx(float(o[N_OBS]) * OBS_SCALE[6] + OBS_CENTER[6],
                                                 abs=1e-5)
