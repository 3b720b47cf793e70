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
    from agents.config import ConfigError, load_config

    p = _bomb(tmp_path / "bomb.yaml")
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="(anchors|aliases).*not allowed"):
        load_config(p, "ppo", "LCEBalloonJump-v0")
    assert time.perf_counter() - t0 < 0.5


def test_yaml_alias_alone_is_refused(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.config import ConfigError, read_yaml

    p = tmp_path / "a.yaml"
    p.write_text("x: &n 3\ny: *n\n")
    with pytest.raises(ConfigError, match=r"line 1: YAML anchors \(&n\)"):
        read_yaml(p)


def test_written_configs_have_no_aliases():
    pytest.importorskip("stable_baselines3")
    from agents.config import dump_yaml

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
    from agents.runlock import LOCK_NAME, RunLock, RunLockedError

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
        assert lock.held and (tmp_path / LOCK_NAME).read_text().strip() == str(os.getpid())
        assert "stale lock" in capsys.readouterr().err
        with pytest.raises(RunLockedError):  # held by this very process
            RunLock(tmp_path).acquire()
    assert not (tmp_path / LOCK_NAME).exists()
    (tmp_path / LOCK_NAME).write_text("garbage")  # unreadable: stale
    with RunLock(tmp_path):
        pass


def test_second_training_into_a_locked_folder_is_refused(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from agents.runlock import LOCK_NAME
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
    from agents.config import TrainConfig

    return TrainConfig(algo="ppo", env_id="LCEBalloonJump-v0", n_envs=1, n_timesteps=64,
                       normalize={"norm_obs": True, "norm_reward": True})


def test_resume_appends_to_monitor_csv(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.train import make_envs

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

    from agents.normalizer import NPZ_KEYS, load_vecnormalize, read_stats, save_vecnormalize
    from lce_jump_env.vector import make_sb3_vec_env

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
    from agents.normalizer import NormalizerError

    d = dict(np.load(path))
    d["obs_mean"] = d["obs_mean"][:-1]
    np.savez(tmp_path / "short.npz", **d)
    with pytest.raises(NormalizerError, match="differ in shape"):
        read_stats(tmp_path / "short.npz")
    (tmp_path / "garbled.npz").write_bytes(b"PK\x03\x04 garbage")
    with pytest.raises(NormalizerError, match="not a readable vecnormalize.npz"):
        read_stats(tmp_path / "garbled.npz")


class _Exploit:
    """Unpickling this runs ``open(marker, "w")``: what a crafted vecnormalize.pkl can do."""

    def __init__(self, marker: str):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_resume_refuses_a_pickled_normaliser_without_trust(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.config import ConfigError
    from agents.train import make_envs

    marker = tmp_path / "pwned"
    (tmp_path / "vecnormalize.pkl").write_bytes(pickle.dumps(_Exploit(str(marker))))
    with pytest.raises(ConfigError, match="pass --trust-pickle"):
        make_envs(_tiny_cfg(), 0, 1, tmp_path, resuming=True)
    assert not marker.exists()


def test_resume_reads_the_npz_not_the_pickle(tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.normalizer import save_vecnormalize
    from agents.train import make_envs
    from lce_jump_env.vector import make_sb3_vec_env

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
    from agents.train import parse_args

    assert parse_args(["--resume", "x", "--trust-pickle"]).trust_pickle
    assert not parse_args(["--resume", "x"]).trust_pickle


def test_records_are_strict_json(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.metrics import strict_json

    text = strict_json({"a": float("nan"), "b": [1.0, float("inf")], "c": np.float64(2.0)})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c}")) == \
        {"a": None, "b": [1.0, None], "c": 2.0}


def test_chaos_metrics_jsonl_is_strict_json(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.callbacks import ChaosMetricsCallback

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
