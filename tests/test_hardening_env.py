"""Round 3 of the hardening (docs/hardening.md): the env's options and actions, the same
checks in the single env, the vector env and the SB3 adapter; and the plant options
``param_jitter`` (plants that beat) and ``drift``."""

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env  # noqa: F401
from lce_jump_env import physics as K
from lce_jump_env.envs.core import EnvSettings, plant_beats
from lce_jump_env.envs.vector import make_sb3_vec_env
from lce_jump_env.params import as_state

CYCLE = "LCEBalloonJumpCycle-v0"


def _single(env_id="LCEBalloonJump-v0", **kw):
    return gym.make(env_id, **kw)


def _vector(env_id="LCEBalloonJump-v0", n=2, **kw):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def _sb3(env_id="LCEBalloonJump-v0", n=2, **kw):
    return make_sb3_vec_env(env_id, n_envs=n, **kw)


MAKERS = [_single, _vector, _sb3]


# ---------------------------------------------------------------------------- 15: action shapes
@pytest.mark.parametrize("n, kw, shape", [(2, {"control": "both"}, (4, 1)),
                                          (4, {}, (2, 2)),
                                          (2, {}, (2,)),
                                          (2, {}, (1, 2)),
                                          (2, {"action_levels": 5}, (2, 1))])
def test_vector_actions_of_another_shape_are_refused(n, kw, shape):
    """(4, 1) on 2 envs of 2 controls was reshaped to (2, 2), (2, 2) on 4 envs of one control
    to (4, 1): only the declared shape is taken, in both vector front ends."""
    a = np.zeros(shape, np.float32) if "action_levels" not in kw else np.zeros(shape, np.int64)
    v = _vector(n=n, warmup=1.0, **kw)
    v.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(" + str(n)):
        v.step(a)
    s = _sb3(n=n, warmup=1.0, **kw)
    s.reset()
    with pytest.raises(ValueError, match=r"actions must have shape \(" + str(n)):
        s.step(a)


def test_the_declared_shapes_step():
    v = _vector(n=2, warmup=1.0, control="both")
    v.reset(seed=0)
    v.step(np.zeros((2, 2), np.float32))
    d = _vector(CYCLE, n=2, action_levels=5)
    d.reset(seed=0)
    d.step(np.array([0, 4]))  # a Discrete batch: one level per env


@pytest.mark.parametrize("make", MAKERS)
def test_a_boolean_is_not_an_action(make):
    """True was taken as level 1 (and as the action 1.0)."""
    env = make(CYCLE, action_levels=5)
    if make is _sb3:
        env.reset()
        with pytest.raises(TypeError, match="not booleans"):
            env.step(np.array([True, False]))
        return
    env.reset(seed=0)
    a = True if make is _single else np.array([True, False])
    with pytest.raises(TypeError, match="not booleans"):
        env.step(a)


# ---------------------------------------------------------------------------- 16: options
BAD = [
    ({"obs_noise": 1e6}, "obs_noise must be <= 1"),
    ({"max_cycle_time": 1e300}, "max_cycle_time must be <= 1000"),
    ({"control_dt": 1e300}, "control_dt must be <= 1000"),
    ({"control_dt": 1e-9}, "control_dt must be >= 0.001"),
    ({"rtol": 1.0}, "rtol must be <= 0.001"),
    ({"atol": 0.5}, "atol must be <= 0.001"),
    ({"rtol": 1e-20}, "rtol must be >= 1e-14"),
    ({"init_noise": 1e3}, "init_noise must be <= 0.1"),
    ({"action_levels": 10 ** 8}, r"action_levels must be 0 .* or in \[2, 1001\]"),
    ({"warmup": 1e300}, "warmup must be <= 10000"),
    ({"drift": 0.7}, "drift .* must be < 0.5"),
    ({"drift": -0.01}, "drift must be >= 0"),
    ({"event_jitter": float("nan"), "decision": "cycle"}, "event_jitter must be finite"),
]


@pytest.mark.parametrize("make", MAKERS)
@pytest.mark.parametrize("kw, match", BAD)
def test_unbounded_options_are_refused_with_their_range(make, kw, match):
    with pytest.raises(ValueError, match=match):
        make(**kw)


@pytest.mark.parametrize("make", MAKERS)
def test_start_noise_is_bounded(make):
    """start_noise = 10 drew r < 0, phi < 0 or y in the substrate (15 of 40 resets failed)."""
    with pytest.raises(ValueError, match="start_noise must be <= 0.1"):
        make("LCEBalloonJumpCapture-v0", start_noise=10.0)


def test_start_noise_draws_are_physical_starts():
    """At the bound every draw is a physical start (as_state) and every reset succeeds; the
    same draws in the single and the vector env."""
    st = EnvSettings.from_kwargs(**{**gym.spec("LCEBalloonJumpCapture-v0").kwargs,
                                    "start_noise": 0.1})
    starts = []
    for seed in range(200):
        s, _, _ = st.draw_start(np.random.default_rng(seed), None)
        as_state(s)
        starts.append(s)
    starts = np.array(starts)
    assert (starts[:, 4] >= 0).all() and (starts[:, 2] > 0).all()
    v = _vector("LCEBalloonJumpCapture-v0", n=20, start_noise=0.1)
    ov, _ = v.reset(seed=0)
    e = _single("LCEBalloonJumpCapture-v0", start_noise=0.1)
    for i in (0, 7, 19):
        np.testing.assert_array_equal(e.reset(seed=i)[0], ov[i])


def test_reset_params_are_checked_as_set_params_checks_them():
    """reset(options={'params': {'I': 0.01}}) was accepted while set_params refused it."""
    e = _single(warmup=1.0)
    with pytest.raises(ValueError, match="would make I negative"):
        e.unwrapped.set_params({"I": 0.01})
    with pytest.raises(ValueError, match="would make I negative"):
        e.reset(seed=0, options={"params": {"I": 0.01}})
    v = _vector(warmup=1.0)
    with pytest.raises(ValueError, match="would make I negative"):
        v.reset(seed=0, options={"params": {"I": 0.01}})
    e.reset(seed=0, options={"params": {"I": 0.05}})  # the edge of the band is allowed


def test_reset_warmup_is_checked_as_the_constructor_checks_it():
    e = _single(warmup=1.0)
    with pytest.raises(ValueError, match=r"options\['warmup'\] must be <= 10000"):
        e.reset(seed=0, options={"warmup": 1e300})
    with pytest.raises(ValueError, match=r"options\['warmup'\] must be >= 0"):
        _vector(warmup=1.0).reset(seed=0, options={"warmup": -1.0})


def test_the_bounds_keep_the_defaults_and_the_registered_variants():
    for env_id in lce_jump_env.envs.variants.VARIANTS:
        _single(env_id)
    _single(init_noise=0.1, rtol=1e-3, atol=1e-3, control_dt=1e-3, obs_noise=1.0)


# ---------------------------------------------------------------------------- plants that beat
def test_a_dead_plant_is_recognised():
    """Seed 20001 of param_jitter = 0.02 drew a plant that never beats (its beating dies 2
    time units into the warm-up, under a = 0 and a = +1 alike); the nominal plant beats."""
    st = EnvSettings.from_kwargs(task="periodic", decision="cycle", param_jitter=0.02)
    rng = np.random.default_rng(0)
    nominal = st.plant.params.as_array()
    s, _, _ = st.draw_start(rng, None)
    assert plant_beats(nominal, s, st.solver)
    from gymnasium.utils import seeding

    s, pa, _ = st.draw_start(seeding.np_random(20001)[0], None)
    assert not plant_beats(pa, s, st.solver)


@pytest.mark.parametrize("jitter", [0.02, 0.05])
def test_param_jitter_draws_only_plants_that_beat(jitter):
    """On 40 seeds every plant beats to the end of its episode under a = 0 (7 and 8 of them
    did not), the draws are reproducible and the same in the three front ends."""
    n = 40
    v = _vector(CYCLE, n=n, param_jitter=jitter)
    _, info = v.reset(seed=20000)
    draws = info["plant_draws"]
    assert (draws >= 1).all() and (draws > 1).sum() >= 7
    for _ in range(120):
        v.step(np.zeros((n, 1), np.float32))
    venv = v.unwrapped if hasattr(v, "unwrapped") else v
    core = venv.core
    beating = core.T - core.ACC[:, K.A_T_SWITCH] < venv.settings.decision.max_cycle_time
    assert beating.all(), np.flatnonzero(~beating)
    e = _single(CYCLE, param_jitter=jitter)
    s = _sb3(CYCLE, n=2, param_jitter=jitter)
    s.seed(20001)
    s.reset()
    for i in (1, 7):
        _, inf = e.reset(seed=20000 + i)
        assert inf["plant_draws"] == draws[i]
        np.testing.assert_array_equal(e.unwrapped.params.as_array(), core.PLANT[i])
    assert s.reset_infos[0]["plant_draws"] == draws[1]
    np.testing.assert_array_equal(s.core.PLANT[0], core.PLANT[1])


def test_without_jitter_nothing_is_redrawn_or_reported():
    _, info = _single(CYCLE).reset(seed=20001)
    assert "plant_draws" not in info


# ---------------------------------------------------------------------------- drift
def test_drift_moves_the_lamp_and_the_substrate_slowly_and_reproducibly():
    """drift = 0.02: I and E move linearly from the episode's plant to within 2 % of it over
    400 time units, then hold; the controllers' nominal model stays; same in the three front
    ends."""
    e = _single(CYCLE, drift=0.02).unwrapped
    e.reset(seed=3)
    p0 = e.core.PLANT[0].copy()
    d = e.core.DRIFT[0].copy()
    assert (np.abs(d) <= 0.02).all() and (d != 0).all()
    Is, Es, ts = [], [], []
    for _ in range(200):
        e.step(np.zeros(1, np.float32))
        ts.append(e.core.T[0])
        Is.append(e.core.PB[0, K.I_])
        Es.append(e.core.P[0, K.E_])
    Is, Es, ts = np.array(Is), np.array(Es), np.array(ts)
    assert ts[-1] > 400
    # each decision took the drift at its start: I/I0 - 1 = d_I * min(t_start / 400, 1)
    t_start = np.r_[0.0, ts[:-1]]
    np.testing.assert_allclose(Is / p0[K.I_] - 1, d[0] * np.minimum(t_start / 400, 1), atol=1e-15)
    np.testing.assert_allclose(Es / p0[K.E_] - 1, d[1] * np.minimum(t_start / 400, 1), atol=1e-15)
    assert e.settings.plant.params.I == 0.51
    snap = e.core.snapshot(sensed=True)
    np.testing.assert_array_equal(snap["PB"][0], e.settings.plant.params.as_array())
    # reproducible, and the same in the vector env and the SB3 adapter
    obs = []
    for make in (_vector, _sb3):
        v = make(CYCLE, n=2, drift=0.02)
        if make is _sb3:
            v.seed(3)
            o = v.reset()
        else:
            o, _ = v.reset(seed=3)
        rows = [o[0]]
        for _ in range(30):
            rows.append(v.step(np.zeros((2, 1), np.float32))[0][0])
        obs.append(np.array(rows))
    e2 = _single(CYCLE, drift=0.02)
    o, _ = e2.reset(seed=3)
    rows = [o] + [e2.step(np.zeros(1, np.float32))[0] for _ in range(30)]
    np.testing.assert_array_equal(obs[0], np.array(rows))
    np.testing.assert_array_equal(obs[1], np.array(rows))


def test_drift_changes_the_plant_and_nothing_else_at_the_start():
    a, b = _single(CYCLE), _single(CYCLE, drift=0.02)
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    np.testing.assert_array_equal(oa, ob)  # the drift starts at 0
    for _ in range(40):
        oa, *_ = a.step(np.zeros(1, np.float32))
        ob, *_ = b.step(np.zeros(1, np.float32))
    assert not np.array_equal(oa, ob)


def test_a_planners_copy_neither_drifts_nor_decides_late():
    """A copy of a drifting, late-deciding env is a model: it keeps the parameters it was given
    and stops at the exact event (rdot = 0 at r max)."""
    from lce_jump_env.plant import plant_of

    v = _vector(CYCLE, n=2, event_jitter=0.05, drift=0.02, param_jitter=0.02)
    v.reset(seed=0)
    for _ in range(3):
        v.step(np.zeros((2, 1), np.float32))
    p = plant_of(v)
    sim = p.clone([0], 2)
    sim.step(np.zeros(2, np.float32))
    assert sim.ok.all()
    np.testing.assert_array_equal(sim.PB, np.tile(p.PB[0], (2, 1)))
    assert np.abs(sim.rdot).max() < 1e-6 < abs(p.rdot[0])


def test_a_start_that_cannot_beat_is_named():
    """A jittered plant reset at rest at its dark radius (below R_p) never beats: after the
    redraws the error names the start, not only the jitter."""
    e = _single(CYCLE, param_jitter=0.01, warmup=0.0)
    with pytest.raises(ValueError, match="from the episode's start .* a start that beats"):
        e.reset(seed=0, options={"state": [1.2, 0.0, 1.115, 0.0, 0.0]})
