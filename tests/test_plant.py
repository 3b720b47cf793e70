"""The public plant model ``BalloonBatch``: copies, steps of some rows, readouts, and the
nominal-parameter check that single and vector envs share."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env
from lce_jump_env import BalloonBatch, plant_of
from lce_jump_env.envs.env import LCEBalloonJumpEnv
from lce_jump_env.plant import HIST_LEN, OK, SECTION_IDX, STATE_ARRAYS
from lce_jump_env.envs.vector import LCEBalloonJumpVectorEnv


def _venv(n: int = 3, env_id: str = "LCEBalloonJumpCycle-v0", **kw) -> LCEBalloonJumpVectorEnv:
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    venv.reset(seed=5)
    return venv


def test_the_envs_hold_a_plant():
    assert lce_jump_env.BalloonBatch is BalloonBatch
    env = LCEBalloonJumpEnv(warmup=1.0)
    assert plant_of(env) is env.core and env.core.n == 1
    assert plant_of(gym.make("LCEBalloonJump-v0", warmup=1.0)) is not None  # through wrappers
    venv = _venv(2)
    assert plant_of(venv) is venv.core and venv.core.n == 2
    with pytest.raises(TypeError, match="MPCController needs an LCEBalloonJump env"):
        plant_of(gym.make("CartPole-v1"), "MPCController")


def test_clone_steps_like_the_env_and_leaves_it_alone():
    venv = _venv(3)
    plant = venv.core
    before = plant.snapshot()
    sim = plant.clone([2, 0], 2)
    assert sim.n == 4 and sim.config is plant.config
    np.testing.assert_array_equal(sim.states(), plant.states([2, 2, 0, 0]))
    a = np.array([0.3, -0.7, 0.3, -0.7], np.float32)
    status = sim.step(a)
    assert status.shape == (4,) and (status == OK).all() and sim.ok.all()
    for k in STATE_ARRAYS:  # the env's own batch is untouched
        np.testing.assert_array_equal(getattr(plant, k), before[k])
    # the env, stepped with the same actions, lands where the copies did, bit for bit
    obs, r, *_ = venv.step(np.array([[-0.7], [0.0], [0.3]], np.float32))
    np.testing.assert_array_equal(plant.states([2, 0]), sim.states([0, 3]))
    np.testing.assert_array_equal(r[[2, 0]], sim.reward[[0, 3]])
    np.testing.assert_array_equal(plant.t[[2, 0]], sim.t[[0, 3]])
    assert not np.array_equal(sim.states([0]), sim.states([1]))  # the actions mattered
    with pytest.raises(ValueError, match="positive integer"):
        plant.clone([0], 0)


def test_step_leaves_the_other_rows_as_they_are():
    venv = _venv(3)
    sim = venv.core.clone(None, 1)
    t0, s0 = sim.t, sim.states()
    status = sim.step([0.5], [1])
    assert status.tolist() == [OK]
    assert sim.t[1] > t0[1]
    np.testing.assert_array_equal(sim.t[[0, 2]], t0[[0, 2]])
    np.testing.assert_array_equal(sim.states([0, 2]), s0[[0, 2]])
    mask = np.array([True, False, True])
    sim.step(np.zeros(2), mask)
    assert (sim.t[mask] > t0[mask]).all() and sim.t[1] > t0[1]


def test_readouts_name_the_state_columns():
    venv = _venv(2)
    p = venv.core
    S = p.states()
    for j, name in enumerate(("y", "ydot", "r", "rdot", "phi")):
        np.testing.assert_array_equal(getattr(p, name), S[:, j])
    np.testing.assert_array_equal(p.section_state(), S[:, SECTION_IDX])
    assert SECTION_IDX == [0, 1, 2, 4]
    y = p.y
    y[:] = -1.0  # readouts are copies
    assert (p.y != -1.0).all()
    assert p.status.dtype == np.int64 and p.ok.dtype == bool
    # on the cycle variant every decision starts at a maximum of r: rdot is 0 at the section
    sec = p.section_state()
    q = p.clone([0], 1)
    q.set_section_state(sec[1], [0])
    np.testing.assert_array_equal(q.states()[0], [*sec[1, :3], 0.0, sec[1, 3]])
    q.set_state([1.5, 0.0, 1.0, 0.0, 0.1])
    np.testing.assert_array_equal(q.states()[0], [1.5, 0.0, 1.0, 0.0, 0.1])


def test_recent_apexes_match_the_apex_history():
    venv = _venv(2, "LCEBalloonJump-v0")
    for _ in range(40):
        venv.step(np.zeros((2, 1), np.float32))
    p = venv.core
    for k in range(2):
        full = p.apex_history(k, episode_only=False)
        assert p.apex_count([k])[0] >= full.size > 4
        np.testing.assert_array_equal(p.recent_apexes(4, [k])[0], full[-4:])
    assert p.recent_apexes(HIST_LEN).shape == (2, HIST_LEN)
    with pytest.raises(ValueError, match="q must lie"):
        p.recent_apexes(HIST_LEN + 1)
    m = p.episode_metrics(0)
    assert m["n_apexes"] > 0 and m["mean_apex_height"] > 0
    assert {k: v for k, v in venv.episode_metrics(0).items() if k != "K"} == \
        {k: v for k, v in m.items() if k != "K"}


def test_sensed_clone_is_the_planners_view():
    venv = _venv(2, observe_phi=False, obs_noise=1e-3, param_jitter=0.02)
    venv.step(np.zeros((2, 1), np.float32))
    p = venv.core
    sim = p.clone(None, 1, sensed=True, phi=np.array([0.1, 0.2]))
    np.testing.assert_array_equal(sim.phi, [0.1, 0.2])
    np.testing.assert_array_equal(sim.states()[:, :4], p.sensor_state()[:, :4])
    assert not np.array_equal(sim.states()[:, :4], p.states()[:, :4])  # noise
    nominal = p.config.plant.params.as_array()
    np.testing.assert_array_equal(sim.nominal_params, np.tile(nominal, (2, 1)))
    assert not np.array_equal(p.nominal_params, sim.nominal_params)  # the plant differs


@pytest.mark.parametrize("make", [
    lambda: LCEBalloonJumpEnv(warmup=1.0),
    lambda: LCEBalloonJumpVectorEnv(num_envs=2, warmup=1.0),
])
def test_set_params_checks_the_band_in_single_and_vector_envs(make):
    env = make()
    with pytest.raises(ValueError, match="would make I negative"):
        env.set_params({"I": 0.01})  # the band is 0.05: I - 0.05 < 0
    env.set_params({"I": 0.05})  # the edge is allowed
    env.reset(seed=0)
    I = env.get_params()[0].I if isinstance(env, LCEBalloonJumpVectorEnv) else env.params.I
    assert I == 0.05


def test_set_params_checks_the_radius_band_and_keeps_the_old_set():
    env = LCEBalloonJumpEnv(control="painting_radius", radius_band=0.2, warmup=1.0)
    nominal = env.params
    with pytest.raises(ValueError, match="would make R_p <= 0"):
        env.set_params({"R_p": 0.2})
    env.reset(seed=0)
    assert env.params == nominal
    env.set_params(nominal.replace(I=0.01))  # the intensity is not controlled here
    env.reset(seed=0)
    assert env.params.I == 0.01
