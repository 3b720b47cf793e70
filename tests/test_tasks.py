"""Tasks: validation, the reward formulas, the kernel against the reference, the registrations."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env  # noqa: F401  (registers the envs)
from lce_jump_env import physics as K
from lce_jump_env.analysis import detect_period
from lce_jump_env.envs.variants import VARIANTS
from lce_jump_env.envs.tasks import (
    TASKS,
    ChaoticTask,
    HeightTask,
    PeriodicTask,
    TargetHeightTask,
    make_task,
    reference_return_reward,
)


def test_make_task_builds_each_task_from_its_name():
    for name, cls in TASKS.items():
        t = make_task(name)
        assert isinstance(t, cls) and t.name == name
        assert t.term_names[1:] == ("reward_ctrl", "reward_light")
    assert make_task("periodic", {"period": 3}).period == 3


@pytest.mark.parametrize(
    "name, kwargs, exc, match",
    [
        ("nope", {}, ValueError, "unknown task"),
        ("periodic", {"perod": 2}, TypeError, "unknown task_kwargs"),
        ("periodic", {"period": 0}, ValueError, "period"),
        ("periodic", {"period": 1.5}, ValueError, "whole number"),
        ("periodic", {"sigma": 0.0}, ValueError, "sigma"),
        ("periodic", {"tol": -1.0}, ValueError, "tol"),
        ("chaotic", {"lags": float("nan")}, ValueError, "finite"),
        ("target_height", {"target": -1.0}, ValueError, "target"),
        ("height", {"w_light": "a lot"}, TypeError, "number"),
    ],
)
def test_bad_task_kwargs_raise_clear_errors(name, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        make_task(name, kwargs)


def test_reference_formulas_on_hand_made_returns():
    h = [2.0, 3.0, 2.0, 3.5]
    r, e, ok = reference_return_reward(PeriodicTask(period=2, sigma=0.5, tol=0.6), h)
    assert e == pytest.approx(0.5) and r == pytest.approx(math.exp(-1.0)) and ok
    r, e, ok = reference_return_reward(PeriodicTask(period=1), [2.0, 2.0])
    assert e == 0.0 and r == 1.0 and ok
    r, e, ok = reference_return_reward(PeriodicTask(period=3), [2.0, 2.0])
    assert r == 0.0 and math.isnan(e) and not ok  # not enough history
    shaped = PeriodicTask(period=2, sigma=0.5, tol=0.6, target=3.0, w_target=2.0, sigma_target=1.0)
    r, e, ok = reference_return_reward(shaped, h)  # the shaping term adds, the error is unchanged
    assert r == pytest.approx(math.exp(-1.0) + 2.0 * math.exp(-0.5)) and e == pytest.approx(0.5) and ok
    r, e, ok = reference_return_reward(shaped, [3.5])
    assert r == pytest.approx(2.0 * math.exp(-0.5)) and math.isnan(e) and not ok
    r, d, ok = reference_return_reward(ChaoticTask(lags=3, sigma=1.0), h)
    assert d == pytest.approx(0.5) and r == pytest.approx(0.5) and ok
    r, d, ok = reference_return_reward(ChaoticTask(lags=3), [2.0, 3.0, 2.0])
    assert d == 0.0 and r == 0.0 and not ok  # a repeat earns nothing
    r, e, ok = reference_return_reward(TargetHeightTask(target=3.0, sigma=1.0), h)
    assert e == pytest.approx(0.5) and r == pytest.approx(math.exp(-0.5))
    r, e, ok = reference_return_reward(HeightTask(w_main=2.0), h)
    assert r == 7.0 and not ok
    r, e, ok = reference_return_reward(HeightTask(w_main=2.0, offset=4.0), h)
    assert r == -1.0 and not ok


def _ring(seq: np.ndarray, L: int = 96) -> np.ndarray:
    hist = np.zeros(L)
    for i, v in enumerate(seq):
        hist[i % L] = v
    return hist


@pytest.mark.parametrize("task", [HeightTask(), HeightTask(offset=4.5, w_light=0.0),
                                  PeriodicTask(), PeriodicTask(period=3, sigma=0.1),
                                  PeriodicTask(target=5.89, w_target=0.5, sigma_target=0.3),
                                  ChaoticTask(), ChaoticTask(lags=2), TargetHeightTask(target=2.5)])
def test_kernel_return_reward_matches_the_reference(task):
    rng = np.random.default_rng(1)
    arr = task.as_array()
    for n in [1, 2, 3, 5, 40, 150]:  # 150 > the ring length: wraps around
        seq = rng.uniform(1.0, 5.0, n)
        seq[-1] = seq[-1 - task.lag] if task.lag and n > task.lag + 1 and n % 2 else seq[-1]
        r, e, ok = K._return_reward(arr, _ring(seq), n)
        r_ref, e_ref, ok_ref = reference_return_reward(task, seq)
        assert r == r_ref and ok == ok_ref
        assert (math.isnan(e) and math.isnan(e_ref)) or e == e_ref


def test_kernel_period_detection_matches_analysis_detect_period():
    rng = np.random.default_rng(2)
    cases = [rng.uniform(1, 5, 60)]
    for k in (1, 2, 3, 5, 16):
        base = rng.uniform(1, 5, k)
        seq = np.concatenate([rng.uniform(1, 5, 30), np.tile(base, 100 // k)])
        cases.append(seq + rng.normal(0, 1e-4, seq.size))
    cases.append(np.tile([1.0, 2.0], 3))  # too short for the rule
    for seq in cases:
        n = seq.size
        got = K._detect_period(_ring(seq), n, 16, 1e-3)
        want = detect_period(seq[-96:], max_period=16, rtol=0.0, atol=1e-3) or 0
        assert got == want


def test_variants_are_json_able_and_registered_with_limits_and_vector_entry_points():
    assert "LCEBalloonJump-v0" in VARIANTS
    for env_id, (kwargs, steps) in VARIANTS.items():
        json.dumps(kwargs)
        spec = gym.spec(env_id)
        assert spec.max_episode_steps == steps > 0
        assert spec.vector_entry_point == "lce_jump_env.envs.vector:LCEBalloonJumpVectorEnv"
        assert spec.entry_point == "lce_jump_env.envs.env:LCEBalloonJumpEnv"
        spec.to_json()


@pytest.mark.parametrize("env_id", sorted(VARIANTS))
def test_every_variant_resets_and_steps(env_id):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs) and np.isfinite(reward)
    task = env.unwrapped.settings.task
    assert reward == pytest.approx(sum(info[n] for n in task.term_names))
    assert not terminated and not truncated


@pytest.mark.slow
def test_regimes_of_the_uncontrolled_balloon():
    """Zero action: the periodic task starts chaotic, the chaotic task starts periodic."""
    periods_p, periods_c = [], []
    for seed in range(6):
        env = gym.make("LCEBalloonJump-v0")
        env.reset(seed=seed)
        for _ in range(400):
            *_, info = env.step(np.zeros(1, np.float32))
        periods_p.append(info["episode_period"])
        env = gym.make("LCEBalloonJumpChaotic-v0")
        env.reset(seed=seed)
        for _ in range(200):
            *_, info = env.step(np.zeros(1, np.float32))
        periods_c.append(info["episode_period"])
    assert sum(p == 0 for p in periods_p) >= 5  # chaotic jumping at I = 0.51
    assert sum(p > 0 for p in periods_c) >= 5  # periodic jumping at I = 0.44
