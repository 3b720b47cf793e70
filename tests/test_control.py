"""The run-time controllers as a user meets them after ``pip install``: the shipped models by
name, from the installed package alone, and a policy that refuses an env it was not made for."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env
from lce_jump_env.control.policies import MODELS, check_env

ROOT = Path(__file__).resolve().parent.parent


def test_a_policy_names_its_env_by_the_registered_id():
    """A model trained on an override of an id names the id that is that override."""
    from lce_jump_env.control.policies import registered_env

    assert registered_env("LCEBalloonJumpCycle-v0", {"decision": "apex"}) == (
        "LCEBalloonJumpApex-v0", {})
    assert registered_env("LCEBalloonJumpCycle-v0", {"decision": "apex", "obs_noise": 1e-3}) == (
        "LCEBalloonJumpApex-v0", {"obs_noise": 1e-3})
    assert registered_env("LCEBalloonJumpHold-v0", {"decision": "apex"}) == (
        "LCEBalloonJumpApexHold-v0", {})
    assert registered_env("LCEBalloonJump-v0", {}) == ("LCEBalloonJump-v0", {})
    assert lce_jump_env.load_policy("fqi_height_apex").env_id == "LCEBalloonJumpHeightApex-v0"


@pytest.mark.nojit
def test_the_shipped_models_are_listed_and_found_by_name():
    names = lce_jump_env.shipped_models()
    assert "table_period1_apex" in names and "table_period1_cycle" not in names
    assert names == sorted(d.name for d in (ROOT / "lce_jump_env" / "models").iterdir() if d.is_dir())
    by_name = lce_jump_env.load_policy("fqi_height_apex")
    assert by_name.folder == MODELS / "fqi_height_apex"
    with pytest.raises(FileNotFoundError, match="the name of a shipped one: .*fqi_height_apex"):
        lce_jump_env.load_policy("no_such_model")


def _policy_on(name, env_id, **kw):
    pol = lce_jump_env.load_policy(name)
    env = gym.make(env_id, **kw)
    env.reset(seed=0)
    return pol, env


@pytest.mark.parametrize("name, env_id, kw, named", [
    # the cases: each ran silently to 0 % before
    ("table_period1_apex", "LCEBalloonJump-v0", {}, "decision: made for 'apex', this env has 'fixed'"),
    ("table_period1_apex", "LCEBalloonJumpCycle-v0", {}, "decision: made for 'apex', this env has 'cycle'"),
    ("table_period2_cycle", "LCEBalloonJumpPeriod2-v0", {}, "decision: made for 'cycle'"),
    ("fqi_height_apex", "LCEBalloonJumpCycle-v0", {"task": "height"}, "decision"),
    ("fqi_height_apex", "LCEBalloonJumpCycle-v0", {"decision": "apex"}, "task: made for HeightTask"),
])
def test_a_policy_refuses_an_env_it_was_not_made_for(name, env_id, kw, named):
    pol, env = _policy_on(name, env_id, **kw)
    with pytest.raises(ValueError, match=fr"\({name}\) was made for gym.make.*{named}"):
        pol.reset(seed=0, env=env)


def test_a_policy_takes_its_env_with_the_benchmarks_conditions():
    """The start, the sensor and hidden perturbations of the plant may differ (robustness)."""
    pol = lce_jump_env.load_policy("table_period1_apex")
    for kw in ({}, {"obs_noise": 1e-3}, {"observe_phi": False}, {"param_jitter": 0.02}):
        env = gym.make(pol.env_id, **pol.env_kwargs, **kw)
        obs, info = env.reset(seed=1)
        pol.reset(seed=1, env=env)
        a = pol.act(obs, info)
        assert env.action_space.contains(a.astype(env.action_space.dtype))
    # the hold env is the same problem from other starts: the apex models run it
    env = gym.make("LCEBalloonJumpHold-v0", decision="apex")
    env.reset(seed=0)
    check_env(pol, env)


def test_a_policy_refuses_an_env_that_is_not_a_balloon():
    pol = lce_jump_env.load_policy("ppo_periodic")
    with pytest.raises(ValueError, match=r"\(ppo_periodic\) controls the balloon env .*CartPole-v1, which is not a balloon env"):
        pol.reset(seed=0, env=gym.make("CartPole-v1"))


def test_the_wheel_holds_the_controllers_and_they_load_outside_the_repository(tmp_path):
    """``pip install`` gives the controllers and the shipped models: the package built as a
    wheel, unpacked alone on ``sys.path``, loads a shipped table and an SB3 model by name from
    another directory, and needs nothing from the repository's ``agents/``."""
    pytest.importorskip("torch")
    pytest.importorskip("scipy")
    out = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps",
                          "--no-build-isolation", "-q", "-w", str(tmp_path / "wheel")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    (whl,) = (tmp_path / "wheel").glob("lce_jump_env-*.whl")
    site = tmp_path / "site"
    zipfile.ZipFile(whl).extractall(site)
    assert (site / "lce_jump_env" / "models" / "table_period1_apex" / "table.npz").is_file()
    code = ("import lce_jump_env, importlib.util as u\n"
            "assert lce_jump_env.__file__.startswith(%r), lce_jump_env.__file__\n"
            "assert u.find_spec('agents') is None\n"
            "for n in ('table_period1_apex', 'ppo_chaotic'):\n"
            "    p = lce_jump_env.load_policy(n)\n"
            "    print(n, p.env_id, p.env_kwargs, p.folder.is_relative_to(%r))\n") % (str(site), str(site))
    work = tmp_path / "elsewhere"
    work.mkdir()
    run = subprocess.run([sys.executable, "-c", code], cwd=work, capture_output=True, text=True,
                         timeout=300, env={**os.environ, "PYTHONPATH": str(site),
                                           "NUMBA_CACHE_DIR": str(tmp_path / "numba")})
    assert run.returncode == 0, run.stderr
    lines = run.stdout.split("\n")
    assert lines[0] == "table_period1_apex LCEBalloonJumpApex-v0 {} True"
    assert lines[1].startswith("ppo_chaotic LCEBalloonJumpChaotic-v0") and lines[1].endswith("True")


def test_a_policy_that_checked_its_env_acts_as_before():
    """The check changes nothing: the first actions on a seed equal those without the env."""
    pol = lce_jump_env.load_policy("table_period1_apex")
    env = gym.make(pol.env_id, **pol.env_kwargs)
    obs, info = env.reset(seed=3)
    pol.reset(seed=3, env=env)
    a1 = pol.act(obs, info)
    pol.reset(seed=3)
    a2 = pol.act(obs, info)
    np.testing.assert_array_equal(a1, a2)


@pytest.mark.nojit
def test_every_env_option_is_either_the_problem_or_a_condition():
    """A new env option must be classified: part of the problem a policy checks, or a
    condition (start, sensor, plant perturbation, solver) it may meet changed."""
    import inspect

    from lce_jump_env.control.policies import _PROBLEM, CONDITION_OPTIONS
    from lce_jump_env.envs.core import EnvSettings

    options = set(inspect.signature(EnvSettings.from_kwargs).parameters) - {"cls"}
    problem_options = {"task", "task_kwargs", "control", "decision", "control_dt", "params",
                       "param_ranges", "intensity_band", "radius_band", "n_obs_apexes",
                       "max_cycle_time", "action_levels", "obs_mode"}
    assert set(_PROBLEM) <= problem_options
    assert options - problem_options - CONDITION_OPTIONS == set(), "classify the new options"
    assert not problem_options & CONDITION_OPTIONS
