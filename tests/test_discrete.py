"""The discrete-action option of the envs (``action_levels``) and the categorical policies that
:mod:`agents.distill` trains on it."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import lce_jump_env  # noqa: F401
from lce_jump_env.params import check_number

LEVELS = np.linspace(-1, 1, 21).astype(np.float32)


# ------------------------------------------------------------------------------------ the env
def test_spaces_and_both_checkers():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gym.make("LCEBalloonJumpCycle-v0", action_levels=21)
    assert env.action_space == spaces.Discrete(21)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check(gym.make("LCEBalloonJumpCycle-v0", action_levels=21).unwrapped)
    dual = gym.make("LCEBalloonJumpDual-v0", action_levels=5)
    assert dual.action_space == spaces.MultiDiscrete([5, 5])
    check_env(dual.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", ["LCEBalloonJumpCycle-v0", "LCEBalloonJump-v0"])
def test_level_steps_like_its_float32_action(env_id):
    """Level k and the continuous action ``linspace(-1, 1, n)[k]`` (float32) step the plant
    alike, bit for bit: observations, rewards and infos."""
    d, c = gym.make(env_id, action_levels=21), gym.make(env_id)
    od, _ = d.reset(seed=7)
    oc, _ = c.reset(seed=7)
    assert np.array_equal(od, oc)
    rng = np.random.default_rng(1)
    for _ in range(60):
        k = int(rng.integers(21))
        rd, rc = d.step(k), c.step(LEVELS[k:k + 1])
        assert np.array_equal(rd[0], rc[0]) and rd[1] == rc[1] and rd[2:4] == rc[2:4]
        assert rd[4].keys() == rc[4].keys()


def test_vector_env_and_sb3_adapter_take_levels():
    from lce_jump_env.envs.vector import make_sb3_vec_env

    kw = dict(num_envs=4, vectorization_mode="vector_entry_point")
    vd = gym.make_vec("LCEBalloonJumpCycle-v0", action_levels=21, **kw)
    vc = gym.make_vec("LCEBalloonJumpCycle-v0", **kw)
    assert vd.single_action_space == spaces.Discrete(21)
    assert vd.action_space == spaces.MultiDiscrete([21] * 4)
    vd.reset(seed=3)
    vc.reset(seed=3)
    for k in ([0, 5, 20, 10], [20, 20, 0, 3]):
        a, b = vd.step(np.array(k)), vc.step(LEVELS[k][:, None])
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    s = make_sb3_vec_env("LCEBalloonJumpCycle-v0", n_envs=3, action_levels=21)
    assert s.action_space == spaces.Discrete(21)
    s.reset()
    obs, rew, done, infos = s.step(np.array([1, 2, 3]))
    assert obs.shape == (3, s.observation_space.shape[0]) and np.isfinite(rew).all()


@pytest.mark.parametrize("bad", [21, -1, 2.5, float("nan")])
def test_bad_level_is_named(bad):
    env = gym.make("LCEBalloonJumpCycle-v0", action_levels=21).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(bad)
    v = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     action_levels=21)
    v.reset(seed=0)
    with pytest.raises(ValueError, match="actions"):
        v.step(np.array([0.0, bad]))


@pytest.mark.parametrize("bad,err", [(1, ValueError), (-3, ValueError), (2.5, TypeError),
                                     (True, TypeError), ("21", TypeError)])
def test_bad_action_levels_setting(bad, err):
    with pytest.raises(err, match="action_levels"):
        gym.make("LCEBalloonJumpCycle-v0", action_levels=bad)


def test_check_number():
    assert check_number("x", 3, integer=True, low=0) == 3
    assert check_number("x", np.float32(0.5), low=0, strict=True) == 0.5
    for v, kw in ((0.0, {"low": 0, "strict": True}), (float("inf"), {}), (5, {"high": 4}),
                  (-1, {"low": 0})):
        with pytest.raises(ValueError, match="^x must"):
            check_number("x", v, **kw)
    for v in (True, "1", None, 1.5):
        with pytest.raises(TypeError, match="^x must"):
            check_number("x", v, integer=True)


# --------------------------------------------------------------------- the categorical policy
def test_soft_targets():
    from agents.distill import soft_targets

    Q = np.array([[1.0, 2.0, 3.0], [0.0, -np.inf, 0.0], [5.0, 5.0, 5.0]])
    T = soft_targets(Q, 0.05)
    assert np.allclose(T.sum(1), 1) and T[0].argmax() == 2 and T[0, 2] > 0.99
    assert T[1, 1] == 0 and np.isclose(T[1, 0], 0.5)
    assert np.allclose(T[2], 1 / 3)  # no preference: uniform


def test_exported_student_loads_as_a_policy(tmp_path):
    """A student exported as an SB3 PPO model (``agents.distill.export_sb3``) loads with
    ``lce_jump_env.load_policy``, acts with the levels of its most likely class on the continuous
    env, and matches the student's own argmax; run_episodes == run_single seed by seed."""
    import torch

    from agents.distill import DistillConfig, _Student, export_sb3
    from agents.lib.episodes import run_episodes, run_single
    from lce_jump_env.control.features import wrapper_transform

    cfg = DistillConfig()
    ppo = cfg.ppo()
    torch.manual_seed(0)
    venv = gym.make_vec(cfg.env_id, num_envs=8, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=5)
    F = wrapper_transform(ppo.vec_env_wrapper)(obs)
    st = _Student(ppo, F.shape[1], 21)
    export_sb3(st, ppo, cfg, tmp_path)
    pol = lce_jump_env.load_policy(tmp_path)
    assert pol.env_id == cfg.env_id and "action_levels" not in pol.env_kwargs
    a = pol.batch(8).act_batch(obs)
    assert np.array_equal(a[:, 0], LEVELS[st.logits(F).argmax(1)].astype(np.float64))
    seeds = [20000, 20001, 20002]
    for x, y in zip(run_episodes(pol, seeds, steps=30), run_single(pol, seeds, steps=30)):
        assert x.actions_hash == y.actions_hash and x.episode_return == y.episode_return


def test_float_level_arrays_take_the_checked_path():
    """Float arrays of the action's shape (the fast path of continuous envs) are levels too."""
    env = gym.make("LCEBalloonJumpCycle-v0", action_levels=21).unwrapped
    ref = gym.make("LCEBalloonJumpCycle-v0").unwrapped
    env.reset(seed=1)
    ref.reset(seed=1)
    a, b = env.step(np.array([20.0])), ref.step(LEVELS[20:21])
    assert np.array_equal(a[0], b[0])
    with pytest.raises(ValueError, match="integer levels"):
        env.step(np.array([0.5]))
    v = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     action_levels=21)
    v.reset(seed=0)
    with pytest.raises(ValueError, match="integer levels"):
        v.step(np.array([0.5, 1.0]))  # the declared shape of a Discrete batch: (num_envs,)


def test_evaluate_checks_a_categorical_policy(tmp_path):
    """agents.evaluate's space check accepts a categorical model (one logit per level)."""
    from agents.distill import DistillConfig, _Student, export_sb3
    from agents.evaluate import check_spaces

    cfg = DistillConfig()
    ppo = cfg.ppo()
    st = _Student(ppo, 10 + 9, 21)
    export_sb3(st, ppo, cfg, tmp_path)
    pol = lce_jump_env.load_policy(tmp_path)
    check_spaces(pol)
    pol.layers[-1] = (pol.layers[-1][0][:20], pol.layers[-1][1][:20], pol.layers[-1][2])
    with pytest.raises(ValueError, match="actions"):
        check_spaces(pol)


def test_exported_student_fine_tunes_with_ppo(tmp_path):
    """``agents.train --resume`` continues an exported student with PPO (one rollout)."""
    import json

    from agents.distill import DistillConfig, _Student, export_sb3
    from agents.train import main

    cfg = DistillConfig()
    export_sb3(_Student(cfg.ppo(), 19, 21), cfg.ppo(), cfg, tmp_path)
    (tmp_path / "meta.json").write_text(json.dumps(
        {"segments": [], "num_timesteps": 0, "distill": {"rounds": [], "wall_seconds": 5.0}}))
    assert main(["--resume", str(tmp_path), "--total-timesteps", "4096",
                 "--no-progress-bar"]) == 0
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["num_timesteps"] >= 4096 and meta["wall_seconds_total"] >= 5.0


def test_distill_settings_read_back_from_json():
    """A run's distill.json reads back to the same settings (tuples included); unknown keys
    are named."""
    import json
    from dataclasses import asdict

    from agents.distill import DistillConfig

    c = DistillConfig(betas=(1.0, 0.3), obs_noise=1e-4)
    assert DistillConfig.from_dict(json.loads(json.dumps(asdict(c)))) == c
    with pytest.raises(ValueError, match="unknown DistillConfig keys \\['nope'\\]"):
        DistillConfig.from_dict({"nope": 1})
    with pytest.raises(ValueError, match="betas"):
        DistillConfig(betas=(1.5,))


def test_distill_runs_on_the_round_loop_and_resumes_after_its_last_round(tmp_path):
    """agents.distill shares the round loop of fvi, fqi and tabulate (agents.lib.rounds): each
    round is recorded under ``meta["distill"]`` with its wall time, the best round's student is
    exported, and a rerun with more rounds continues after the last one (the first round's
    record unchanged)."""
    import json

    pytest.importorskip("stable_baselines3")
    from agents.distill import DistillConfig, train

    cfg = DistillConfig(rounds=1, n_envs=2, epochs=1, batch_size=64, eval_episodes=2)
    meta = train(cfg, tmp_path, progress=False)
    assert meta["status"] == "finished" and (tmp_path / "model.zip").is_file()
    first = meta["distill"]["rounds"]
    assert [r["round"] for r in first] == [0] and first[0]["exported"] is True
    assert first[0]["wall_seconds"] >= 0 and meta["best_eval_success"] == first[0]["eval_success"]
    assert meta["distill"]["wall_seconds"] == meta["wall_seconds_total"]
    on_disk = json.loads((tmp_path / "meta.json").read_text())
    assert on_disk["distill"]["rounds"] == first
    meta = train(DistillConfig(rounds=2, n_envs=2, epochs=1, batch_size=64, eval_episodes=2),
                 tmp_path, progress=False)
    rounds = meta["distill"]["rounds"]
    assert [r["round"] for r in rounds] == [0, 1] and rounds[0] == first[0]
    assert rounds[1]["samples"] > rounds[0]["samples"]  # the data of every round are kept
    assert json.loads((tmp_path / "meta.json").read_text())["distill"]["rounds"] == rounds
