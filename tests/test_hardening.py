"""Issue 14: bad, hostile or corrupt input gets a clear error (or a warning and a recomputation),
never a hang, a traceback, lost data or code run from a file. Each test backs a row of
docs/hardening.md."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


# ---------------------------------------------------------------- training (agents/)

def _bomb(path: Path, levels: int = 9) -> Path:
    lines = ["LCEBalloonJump-v0:", "  n_timesteps: 100", "  policy_kwargs:",
             '    a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    prev = "a"
    for i in range(levels):
        name = f"l{i}"
        lines.append(f"    {name}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]")
        prev = name
    path.write_text("\n".join(lines) + "\n")
    return path


def test_yaml_alias_bomb_is_refused_at_once(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.lib.config import ConfigError, load_config

    p = _bomb(tmp_path / "bomb.yaml")
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="(anchors|aliases).*not allowed"):
        load_config(p, "ppo", "LCEBalloonJump-v0")
    assert time.perf_counter() - t0 < 0.5


def test_yaml_alias_alone_is_refused(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.lib.config import ConfigError, read_yaml

    p = tmp_path / "a.yaml"
    p.write_text("x: &n 3\ny: *n\n")
    with pytest.raises(ConfigError, match=r"line 1: YAML anchors \(&n\)"):
        read_yaml(p)


def test_written_configs_have_no_aliases():
    pytest.importorskip("stable_baselines3")
    from agents.lib.config import dump_yaml

    shared = {"net_arch": [64, 64]}
    text = dump_yaml({"a": shared, "b": shared})
    assert "&" not in text and "*" not in text


def test_train_refuses_the_alias_bomb_quickly(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.train import main

    t0 = time.perf_counter()
    rc = main(["--algo", "ppo", "--config", str(_bomb(tmp_path / "bomb.yaml")), "--run-dir",
               str(tmp_path / "run")])
    assert rc == 2 and time.perf_counter() - t0 < 2.0
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("bad, match", [("batch_size: [1, 2]", "batch_size: expected a number"),
                                        ("n_steps: -5", "n_steps must be a whole number >= 1"),
                                        ("gamma: 1.5", r"gamma must lie in \(0, 1\]")])
def test_bad_algo_numbers_leave_no_run_folder(tmp_path, capsys, bad, match):
    pytest.importorskip("stable_baselines3")
    from agents.train import main

    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"LCEBalloonJump-v0:\n  n_timesteps: 100\n  {bad}\n")
    assert main(["--algo", "ppo", "--config", str(cfg), "--run-dir", str(tmp_path / "run")]) == 2
    import re

    assert re.search(match, capsys.readouterr().err)
    assert not (tmp_path / "run").exists()


def test_constructor_failure_removes_the_new_run_folder(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from agents.train import main

    cfg = tmp_path / "c.yaml"
    cfg.write_text("LCEBalloonJump-v0:\n  n_timesteps: 100\n  policy: NoSuchPolicy\n")
    assert main(["--algo", "ppo", "--config", str(cfg), "--run-dir", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "does not make a PPO" in err and "NoSuchPolicy" in err
    assert not (tmp_path / "run").exists()


def test_run_lock_refuses_a_live_pid_and_takes_over_a_dead_one(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from agents.lib.runlock import LOCK_NAME, RunLock, RunLockedError

    # a live process other than this one
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        (tmp_path / LOCK_NAME).write_text(f"{other.pid}\n")
        with pytest.raises(RunLockedError, match=f"in use by another training \\(pid {other.pid}"):
            RunLock(tmp_path).acquire()
    finally:
        other.kill()
        other.wait()
    # now that pid is dead: its lock is stale and is taken over
    with RunLock(tmp_path) as lock:
        assert lock.held and json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == os.getpid()
        assert "stale lock" in capsys.readouterr().err
        with pytest.raises(RunLockedError):  # held by this very process
            RunLock(tmp_path).acquire()
    assert not (tmp_path / LOCK_NAME).exists()
    (tmp_path / LOCK_NAME).write_text("garbage")  # unreadable: stale
    with RunLock(tmp_path):
        pass


def test_second_training_into_a_locked_folder_is_refused(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from agents.lib.runlock import LOCK_NAME
    from agents.train import main

    run = tmp_path / "run"
    run.mkdir()
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        (run / LOCK_NAME).write_text(f"{other.pid}\n")
        rc = main(["--algo", "ppo", "--total-timesteps", "64", "--run-dir", str(run)])
    finally:
        other.kill()
        other.wait()
    assert rc == 2
    err = capsys.readouterr().err
    assert f"pid {other.pid}" in err and "another --run-dir" in err
    assert sorted(p.name for p in run.iterdir()) == [LOCK_NAME]  # nothing written


def _tiny_cfg():
    from agents.lib.config import TrainConfig

    return TrainConfig(algo="ppo", env_id="LCEBalloonJump-v0", n_envs=1, n_timesteps=64,
                       normalize={"norm_obs": True, "norm_reward": True})


def test_resume_appends_to_monitor_csv(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.lib.training import make_envs

    old = '#{"t_start": 1.0, "env_id": "None"}\nr,l,t,episode_mean_apex_height,episode_period\n' \
          '1.5,10,0.1,2.0,1\n'
    (tmp_path / "monitor.csv").write_text(old)
    venv, _, _ = make_envs(_tiny_cfg(), 0, 1, tmp_path, resuming=True)
    venv.venv.results_writer.write_row({"r": 2.5, "l": 20, "t": 0.2, "episode_mean_apex_height": 3.0,
                                        "episode_period": 2})
    venv.venv.results_writer.close()
    text = (tmp_path / "monitor.csv").read_text()
    assert text.startswith(old) and text[len(old):].startswith("2.5,20,0.2,3.0,2")
    # a new run (not resuming) still starts the file afresh
    venv, _, _ = make_envs(_tiny_cfg(), 0, 1, tmp_path, resuming=False)
    venv.venv.results_writer.close()
    assert "1.5,10" not in (tmp_path / "monitor.csv").read_text()


def test_vecnormalize_npz_round_trip_is_data_only(tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import VecNormalize

    from lce_jump_env.control.normalizer import NPZ_KEYS, load_vecnormalize, read_stats, save_vecnormalize
    from lce_jump_env.envs.vector import make_sb3_vec_env

    vn = VecNormalize(make_sb3_vec_env("LCEBalloonJump-v0", n_envs=2), gamma=0.97, clip_obs=5.0)
    vn.reset()
    for _ in range(5):
        vn.step(np.zeros((2, 1), dtype=np.float32))
    path = save_vecnormalize(vn, tmp_path / "vecnormalize.npz")
    with np.load(path, allow_pickle=False) as z:  # readable without pickle
        assert sorted(z.files) == sorted(NPZ_KEYS)
        assert all(z[k].dtype != object for k in z.files)
    back = load_vecnormalize(path, make_sb3_vec_env("LCEBalloonJump-v0", n_envs=2))
    assert np.array_equal(back.obs_rms.mean, vn.obs_rms.mean)
    assert np.array_equal(back.obs_rms.var, vn.obs_rms.var)
    assert back.obs_rms.count == vn.obs_rms.count and back.ret_rms.var == vn.ret_rms.var
    assert (back.gamma, back.clip_obs, back.norm_reward) == (0.97, 5.0, True)
    obs = np.random.default_rng(0).normal(size=(2, vn.observation_space.shape[0]))
    assert np.array_equal(back.normalize_obs(obs), vn.normalize_obs(obs))
    # shape and content are checked
    from lce_jump_env.control.normalizer import NormalizerError

    d = dict(np.load(path))
    d["obs_mean"] = d["obs_mean"][:-1]
    np.savez(tmp_path / "short.npz", **d)
    with pytest.raises(NormalizerError, match="differ in shape"):
        read_stats(tmp_path / "short.npz")
    (tmp_path / "garbled.npz").write_bytes(b"PK\x03\x04 garbage")
    with pytest.raises(NormalizerError, match="not a readable vecnormalize.npz"):
        read_stats(tmp_path / "garbled.npz")


def test_a_normaliser_of_the_reward_only_saves_and_loads(tmp_path):
    """``normalize: {norm_obs: false}``: SB3's VecNormalize then has no observation statistics;
    the npz holds the identity for them, and loading gives the same reward scaling and leaves
    the observation alone (the policy's normaliser too)."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import VecNormalize

    from lce_jump_env.control.normalizer import load_vecnormalize, save_vecnormalize
    from lce_jump_env.control.policies import ObsNormalizer
    from lce_jump_env.envs.vector import make_sb3_vec_env

    vn = VecNormalize(make_sb3_vec_env("LCEBalloonJump-v0", n_envs=2), norm_obs=False)
    vn.reset()
    for _ in range(5):
        vn.step(np.zeros((2, 1), dtype=np.float32))
    path = save_vecnormalize(vn, tmp_path / "vecnormalize.npz")
    back = load_vecnormalize(path, make_sb3_vec_env("LCEBalloonJump-v0", n_envs=2))
    assert not back.norm_obs and back.ret_rms.var == vn.ret_rms.var
    obs = np.random.default_rng(0).normal(size=(2, vn.observation_space.shape[0]))
    assert np.array_equal(back.normalize_obs(obs), obs)
    assert np.array_equal(back.normalize_reward(np.ones(2)), vn.normalize_reward(np.ones(2)))
    assert np.array_equal(ObsNormalizer.load(path)(obs), obs)


class _Exploit:
    """Unpickling this runs ``open(marker, "w")``: what a crafted vecnormalize.pkl can do."""

    def __init__(self, marker: str):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_resume_refuses_a_pickled_normaliser_without_trust(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.lib.config import ConfigError
    from agents.lib.training import make_envs

    marker = tmp_path / "pwned"
    (tmp_path / "vecnormalize.pkl").write_bytes(pickle.dumps(_Exploit(str(marker))))
    with pytest.raises(ConfigError, match="pass --trust-pickle"):
        make_envs(_tiny_cfg(), 0, 1, tmp_path, resuming=True)
    assert not marker.exists()


def test_resume_reads_the_npz_not_the_pickle(tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import VecNormalize

    from lce_jump_env.control.normalizer import save_vecnormalize
    from agents.lib.training import make_envs
    from lce_jump_env.envs.vector import make_sb3_vec_env

    vn = VecNormalize(make_sb3_vec_env("LCEBalloonJump-v0", n_envs=1))
    vn.obs_rms.mean[:] = 0.25
    save_vecnormalize(vn, tmp_path / "vecnormalize.npz")
    marker = tmp_path / "pwned"
    (tmp_path / "vecnormalize.pkl").write_bytes(pickle.dumps(_Exploit(str(marker))))
    venv, _, _ = make_envs(_tiny_cfg(), 0, 1, tmp_path, resuming=True)
    assert isinstance(venv, VecNormalize) and venv.training
    assert np.all(venv.obs_rms.mean == 0.25) and not marker.exists()


def test_train_cli_has_trust_pickle():
    pytest.importorskip("stable_baselines3")
    from agents.lib.training import parse_args

    assert parse_args(["--resume", "x", "--trust-pickle"]).trust_pickle
    assert not parse_args(["--resume", "x"]).trust_pickle


def test_records_are_strict_json(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.lib.metrics import strict_json

    text = strict_json({"a": float("nan"), "b": [1.0, float("inf")], "c": np.float64(2.0)})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c}")) == \
        {"a": None, "b": [1.0, None], "c": 2.0}


def test_chaos_metrics_jsonl_is_strict_json(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.lib.callbacks import ChaosMetricsCallback

    class Rec:
        def pop_episodes(self):
            nan = float("nan")
            return [{"apex_mean": 1.0, "apex_std": 0.0, "apex_max": 1.0, "period": 0.0,
                     "return_error": nan, "returns_to_stabilise": nan, "zero_one_K": nan,
                     "control_effort": 0.0}]

    class Log:
        def record(self, *a):
            pass

        def dump(self, *a):
            pass

    log = tmp_path / "eval" / "chaos_metrics.jsonl"
    cb = ChaosMetricsCallback(Rec(), log_path=str(log))
    cb.model = type("Model", (), {"logger": Log()})()  # BaseCallback.logger is the model's
    cb.num_timesteps = 5
    cb._on_step()
    row = json.loads(log.read_text(), parse_constant=lambda c: pytest.fail(f"bare {c}"))
    assert row["return_error"] is None and row["apex_mean"] == 1.0


# ---------------------------------------------------------------- sweep caches and failed runs
import lce_jump_env as L  # noqa: E402
from lce_jump_env.analysis import cache as sweep_cache  # noqa: E402
from lce_jump_env.analysis import sweeps as sw  # noqa: E402
from lce_jump_env.cli import main as cli  # noqa: E402

TINY = sw.SweepSettings(t_end=60.0, transient=20.0, keep=5)


def _cached_sweep(tmp_path):
    res = sw.bifurcation("I", [0.47, 0.5], settings=TINY, cache_dir=tmp_path, progress=False)
    files = sorted(tmp_path.glob("*/v_*.npz"))
    assert len(files) == 2
    return res, files


@pytest.mark.parametrize("damage", ["truncate", "empty", "garble", "shapes", "other_key"])
def test_corrupt_cache_file_is_recomputed_with_a_warning(tmp_path, damage):
    res, files = _cached_sweep(tmp_path)
    f = files[0]
    if damage == "truncate":
        f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    elif damage == "empty":
        f.write_bytes(b"")
    elif damage == "garble":
        b = bytearray(f.read_bytes())
        b[100:400] = bytes(300)
        f.write_bytes(bytes(b))
    elif damage == "shapes":
        d = dict(np.load(f))
        d["final_state"] = d["final_state"][:, :3]
        np.savez(f, **d)
    else:  # a valid file of the other value, copied over this one
        f.write_bytes(files[1].read_bytes())
    with pytest.warns(RuntimeWarning, match="sweep cache: ignoring"):
        again = sw.bifurcation("I", [0.47, 0.5], settings=TINY, cache_dir=tmp_path, resume=True,
                               progress=False)
    assert again.n_cached == 1
    for a, b in zip(res.runs, again.runs):
        assert a[0].regime.label == b[0].regime.label
        assert np.array_equal(a[0].final_state, b[0].final_state)
    # the recomputed file is whole again
    with np.load(f) as z:
        assert "cache_key" in z.files


def test_cache_file_check_names_the_problem():
    runs = sw.run_many(L.BalloonParams().as_array()[None], np.array([L.DEFAULT_STATE0]), TINY)
    d = sweep_cache._encode(runs)
    sweep_cache._check_cache_arrays(d, 1)
    with pytest.raises(sw.CacheFileError, match="1 runs, expected 2"):
        sweep_cache._check_cache_arrays(d, 2)
    bad = dict(d, kind=d["kind"].astype(float))
    with pytest.raises(sw.CacheFileError, match="kind has dtype float64"):
        sweep_cache._check_cache_arrays(bad, 1)
    with pytest.raises(sw.CacheFileError, match="regime kinds out of range"):
        sweep_cache._check_cache_arrays(dict(d, kind=np.array([99])), 1)


def test_failed_integration_is_failed_not_rest():
    from lce_jump_env import analysis as an
    from lce_jump_env import physics as ph

    for status in (ph.NONFINITE, ph.STEP_UNDERFLOW, ph.NONPHYSICAL):
        reg = an.classify(np.empty((0, 6)), np.empty((0, 2)), n_switches=0, status=status)
        assert reg.kind == "failed" and ph.STATUS_NAMES[status] in reg.note
    S = np.array([[np.nan, 0, 1, 0, 0], L.DEFAULT_STATE0])
    P = np.repeat(L.BalloonParams(E=1e300).as_array()[None], 2, axis=0)
    runs = sw.run_many(P, np.array([L.DEFAULT_STATE0, L.DEFAULT_STATE0]), TINY)
    assert all(r.regime.kind == "failed" for r in runs)
    nan_start = sw.run_many(L.BalloonParams().as_array()[None], S[:1], TINY)[0]
    assert nan_start.regime.kind == "failed" and nan_start.status != 0


def test_sweep_with_failures_exits_non_zero(tmp_path, capsys):
    args = ["bifurcation", "--param", "E", "--start", "1e290", "--stop", "1e300", "--num", "2",
            "--t-end", "60", "--transient", "20", "--no-cache", "--no-progress"]
    assert cli(args) == 3
    out, err = capsys.readouterr()
    assert "failed 100.0%" in out and "rest" not in out
    assert "2 of 2 run(s) FAILED" in err and "step size underflow" in err and "--allow-failures" in err
    assert cli(args + ["--allow-failures"]) == 0


def test_chaos_ensemble_with_nan_eps_reports_failed(capsys):
    rc = cli(["chaos", "--set", "I=0.5", "--t-end", "300", "--transient", "100", "--eps", "nan",
              "--starts", "3"])
    assert rc == 2 and "--eps must be a finite number >= 0" in capsys.readouterr().err
    assert cli(["chaos", "--t-end", "300", "--transient", "100", "--eps", "-1"]) == 2


def test_basin_with_a_non_finite_grid_is_refused(capsys):
    assert cli(["basin", "--y0", "1.2", "inf", "3", "--no-cache", "--no-progress"]) == 2
    assert "need finite START < STOP" in capsys.readouterr().err


# ---------------------------------------------------------------- simulate: memory, rk4, ranges
def test_output_too_large_is_refused_before_allocating():
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"5e\+09 rows .* above the limit of 1 GiB"):
        L.simulate(None, 5.0, dt_out=1e-9)
    assert time.perf_counter() - t0 < 0.5
    with pytest.raises(ValueError, match="above the limit"):
        L.simulate(None, 3000.0, method="rk4", dt=1e-5, dt_out=None)


@pytest.mark.parametrize("E", [1e12, 1e300])
def test_rk4_step_beyond_the_contact_stability_is_refused(E):
    with pytest.raises(ValueError, match=r"too large for the contact stiffness.*dt \* omega_c"):
        L.simulate(dict(E=E), 2.0, method="rk4", dt=1e-4, events_only=True)


def test_rk4_paper_settings_pass_the_stiffness_check():
    from lce_jump_env.simulate import RK4_CONTACT_LIMIT, contact_frequency

    # the paper's step over its whole E range, with a tenfold margin at the step of the tests
    assert 1e-3 * contact_frequency(25000.0) < RK4_CONTACT_LIMIT / 5
    L.simulate(dict(E=25000.0), 1.0, method="rk4", dt=1e-4, events_only=True)


@pytest.mark.parametrize("kw, match", [(dict(t_end=1e19), "beyond the longest run"),
                                       (dict(t_end=1e300), "beyond the longest run"),
                                       (dict(t_end=2.0, method="rk4", dt=1e-300), "choose a larger dt")])
def test_huge_times_and_tiny_steps_are_clear_errors(kw, match):
    with pytest.raises(ValueError, match=match):
        L.simulate(None, **kw)


def test_start_deep_in_the_substrate_is_refused():
    import gymnasium as gym

    with pytest.raises(ValueError, match=r"at most 0.5 r deep"):
        L.simulate(None, 1.0, state0=[-5, 0, 1, 0, 0])
    env = gym.make("LCEBalloonJump-v0")
    with pytest.raises(ValueError, match=r"deep in the substrate"):
        env.reset(seed=0, options={"state": [-50, 0, 1, 0, 0]})
    # a start in shallow contact (as on an orbit) is still accepted
    L.simulate(None, 1.0, state0=[0.95, 0, 1, 0, 0], events_only=True)


# ---------------------------------------------------------------- one-line errors
@pytest.mark.parametrize("argv, match", [
    (["simulate", "--set", "E=1e300", "--t-end", "50"], "integration stopped"),
    (["energy", "--window", "10", "1e300"], "samples, more than"),
    (["bench", "--repeats", "0"], "--repeats must be >= 1"),
    (["simulate", "--period-tol", "-1", "--t-end", "5"], "--period-tol must be a finite positive"),
    (["simulate", "--t-end", "5", "--plot", "no/such/folder/jump.png"], "does not exist"),
    (["bench", "--json", "no/such/folder/b.json"], "does not exist"),
    (["bifurcation", "--param", "I", "--start", "0.4", "--stop", "0.5", "--num", "2",
      "-o", "no/such/folder/b.png", "--no-cache"], "does not exist"),
    (["basin", "--y0", "1.2", "2", "2", "--r0", "1", "1.2", "2", "--json", "no/such/x.json",
      "--no-cache"], "does not exist"),
    (["regime-map", "--x", "I", "0.45", "0.5", "2", "--y", "C0", "0.35", "0.4", "2", "-o",
      "no/such/r.png", "--no-cache"], "does not exist"),
])
def test_cli_bad_input_is_one_line(argv, match, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    assert cli(argv) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err and err.count("\n") == 1
    assert time.perf_counter() - t0 < 5.0  # refused before any long computation


def test_make_sb3_vec_env_refuses_other_envs():
    pytest.importorskip("stable_baselines3")
    from lce_jump_env.envs.vector import make_sb3_vec_env

    with pytest.raises(ValueError, match="'CartPole-v1' is not a balloon env"):
        make_sb3_vec_env("CartPole-v1")


def test_vector_set_params_out_of_range():
    from lce_jump_env.envs.vector import LCEBalloonJumpVectorEnv

    v = LCEBalloonJumpVectorEnv(num_envs=2)
    with pytest.raises(IndexError, match=r"env indices \[7\] out of range.*2 envs"):
        v.set_params({"I": 0.5}, indices=[7])
    v.set_params({"I": 0.5}, indices=[1])


@pytest.mark.parametrize("action, match", [(np.array([0.5 + 1j]), "complex numbers"),
                                           ("0.5", "the string"),
                                           (np.array(["0.5"]), "strings")])
def test_non_real_actions_are_refused(action, match):
    import gymnasium as gym

    env = gym.make("LCEBalloonJump-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(TypeError, match=match):
        env.step(action)
    from lce_jump_env.envs.vector import LCEBalloonJumpVectorEnv

    v = LCEBalloonJumpVectorEnv(num_envs=1)
    v.reset(seed=0)
    with pytest.raises(TypeError, match=match):
        v.step(np.reshape(action, (1, 1)) if not isinstance(action, str) else action)


@pytest.mark.parametrize("options", [[1, 2], "state", 3])
def test_non_dict_reset_options_are_refused(options):
    import gymnasium as gym

    from lce_jump_env.envs.vector import LCEBalloonJumpVectorEnv

    with pytest.raises(TypeError, match="reset options must be a dict"):
        gym.make("LCEBalloonJump-v0").unwrapped.reset(seed=0, options=options)
    with pytest.raises(TypeError, match="reset options must be a dict"):
        LCEBalloonJumpVectorEnv(num_envs=1).reset(seed=0, options=options)


# ---------------------------------------------------------------- a newcomer's first hour
def _extras():
    import tomllib

    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]


def test_zoo_extra_brings_requests_and_enjoy_starts():
    assert any(d.startswith("requests") for d in _extras()["zoo"])
    import importlib.util

    if importlib.util.find_spec("rl_zoo3") is None:  # importing it here would patch gymnasium
        pytest.skip("rl_zoo3 not installed")
    p = subprocess.run([sys.executable, "-m", "rl_zoo3.enjoy", "--help"], capture_output=True,
                       text=True, timeout=120, cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert p.returncode == 0 and "--gym-packages" in p.stdout, p.stderr


def test_human_render_extra(monkeypatch):
    assert any(d.startswith("pygame") for d in _extras()["human"])
    pytest.importorskip("pygame", reason="the human extra (pygame) is not installed")
    import gymnasium as gym

    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = gym.make("LCEBalloonJump-v0", render_mode="human")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()


def test_gitignore_covers_what_the_commands_write():
    p = subprocess.run(["git", "check-ignore", "logs/x", "runs/x", "eval_plots/x", "jump.png",
                        "lce_jump_env/models/ppo_height/eval_plots/a.png"], cwd=ROOT, capture_output=True,
                       text=True)
    if p.returncode == 128:
        pytest.skip("not a git checkout")
    assert len(p.stdout.split()) == 5, p.stdout


def test_main_job_plot_has_a_readable_window():
    pytest.importorskip("matplotlib")
    from lce_jump_env.analysis.plots import plot_time_history

    tr = L.simulate(dict(I=0.51), 200.0, dt_out=0.01)
    fig = plot_time_history(tr)
    assert len(fig.axes) == 6
    lo, hi = fig.axes[1].get_xlim()  # the window column (top right)
    assert hi - lo < 40 and hi >= 199.9
    assert len(plot_time_history(L.simulate(None, 50.0)).axes) == 3  # short run: whole run only
    import matplotlib.pyplot as plt

    plt.close("all")


def test_simulate_says_when_its_time_includes_the_compile(capsys):
    p = subprocess.run([sys.executable, "-m", "lce_jump_env.cli", "simulate", "--t-end", "5"],
                       capture_output=True, text=True, timeout=300, cwd=ROOT,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert p.returncode == 0 and "one-time compile" in p.stdout.splitlines()[0]
    L.simulate(None, 1.0, events_only=True)  # compiled in this process: no note
    assert cli(["simulate", "--t-end", "5"]) == 0
    assert "one-time compile" not in capsys.readouterr().out
