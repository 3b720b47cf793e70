"""Training, resuming and evaluating as subprocesses with tiny budgets; the callbacks' keys;
the RL Zoo entry point."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parent.parent
SMALL = ["--n-envs", "2", "--eval-freq", "256", "--eval-episodes", "2", "--n-eval-envs", "2",
         "--checkpoint-freq", "256", "--no-progress-bar"]


def run(args, cwd=ROOT, check=True, timeout=600):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True,
                       timeout=timeout, env=env)
    if check and p.returncode != 0:
        raise AssertionError(f"{args} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    return p


def tb_tags(run_dir: Path) -> set[str]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags: set[str] = set()
    for ev in run_dir.glob("tb/*/events.out.tfevents.*"):
        acc = EventAccumulator(str(ev))
        acc.Reload()
        tags |= set(acc.Tags()["scalars"])
    return tags


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("runs") / "ppo"
    run(["-m", "agents.train", "--algo", "ppo", "--env", "LCEBalloonJump-v0",
         "--total-timesteps", "512", "--run-dir", str(d), *SMALL])
    return d


def test_ppo_smoke_run_writes_its_folder(ppo_run):
    for name in ("config.yaml", "command.txt", "meta.json", "model.zip", "vecnormalize.npz",
                 "monitor.csv", "eval/evaluations.npz", "eval/chaos_metrics.jsonl",
                 "best/best_model.zip", "best/vecnormalize.npz"):
        assert (ppo_run / name).is_file(), name
    # the normaliser is data only (no pickle beside the model), and no lock is left behind
    assert not (ppo_run / "vecnormalize.pkl").exists() and not (ppo_run / "best/vecnormalize.pkl").exists()
    assert not (ppo_run / "train.lock").exists()
    meta = json.loads((ppo_run / "meta.json").read_text())
    assert meta["package_version"] and meta["git_commit"] and meta["num_timesteps"] >= 512
    assert meta["status"] == "completed"
    assert "agents.train --algo ppo" in (ppo_run / "command.txt").read_text()
    assert list((ppo_run / "checkpoints").glob("model_*_steps.zip"))


def test_callbacks_log_their_keys(ppo_run):
    from agents.lib.callbacks import EVAL_KEYS

    tags = tb_tags(ppo_run)
    for k in EVAL_KEYS + ("mean_reward", "success_rate"):
        assert f"eval/{k}" in tags, k
    rows = [json.loads(line) for line in (ppo_run / "eval/chaos_metrics.jsonl").read_text().splitlines()]
    assert rows and rows[0]["n_episodes"] == 2 and rows[0]["apex_mean"] > 0
    assert 0.0 <= rows[0]["zero_one_K"] <= 1.5


def test_resume_continues_the_step_count(ppo_run, tmp_path):
    import shutil

    d = tmp_path / "ppo"
    shutil.copytree(ppo_run, d)
    before = json.loads((d / "meta.json").read_text())["num_timesteps"]
    run(["-m", "agents.train", "--resume", str(d), "--total-timesteps", str(before + 512),
         "--no-progress-bar", "--eval-freq", "100000"])
    meta = json.loads((d / "meta.json").read_text())
    assert meta["num_timesteps"] >= before + 512
    assert [s["from_steps"] for s in meta["segments"]] == [0, before]
    # monitor.csv keeps the first segment's header and episodes (a rewrite would start a new
    # header line with a new t_start; issue 14, item 4; appending rows: test_hardening)
    first = (ppo_run / "monitor.csv").read_text().splitlines()
    both = (d / "monitor.csv").read_text().splitlines()
    assert len(first) >= 2 and both[:len(first)] == first
    assert sum(line.startswith("#") for line in both) == 1
    from stable_baselines3 import PPO

    assert PPO.load(str(d / "model.zip"), device="cpu").num_timesteps == meta["num_timesteps"]


def test_evaluate_runs_on_a_saved_model(ppo_run, tmp_path):
    p = run(["-m", "agents.evaluate", str(ppo_run), "--episodes", "2", "--out", str(tmp_path)])
    assert "uncontrolled" in p.stdout and "ppo" in p.stdout and "return_error" in p.stdout
    assert (tmp_path / "evaluate_time.png").is_file() and (tmp_path / "evaluate_poincare.png").is_file()


def test_evaluate_missing_model_is_a_clear_error(tmp_path):
    p = run(["-m", "agents.evaluate", str(tmp_path / "nothing")], check=False)
    assert p.returncode == 2 and "model.zip" in p.stderr


def test_sac_smoke_run(tmp_path):
    d = tmp_path / "sac"
    run(["-m", "agents.train", "--algo", "sac", "--env", "LCEBalloonJumpHeight-v0",
         "--total-timesteps", "300", "--run-dir", str(d), *SMALL])
    assert (d / "model.zip").is_file() and (d / "replay_buffer.pkl").is_file()
    assert json.loads((d / "meta.json").read_text())["task"] == "height"


def test_task_override_and_bad_input(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("LCEBalloonJump-v0:\n  n_timesteps: 100\n  n_stepz: 8\n")
    p = run(["-m", "agents.train", "--algo", "ppo", "--config", str(bad), "--run-dir",
             str(tmp_path / "x")], check=False)
    assert p.returncode == 2 and "n_stepz" in p.stderr
    p = run(["-m", "agents.train", "--algo", "dqn"], check=False)
    assert p.returncode == 2 and "invalid choice: 'dqn'" in p.stderr
    p = run(["-m", "agents.train", "--algo", "ppo", "--task", "jumping"], check=False)
    assert p.returncode == 2 and "invalid choice: 'jumping'" in p.stderr
    p = run(["-m", "agents.train", "--resume", str(tmp_path)], check=False)
    assert p.returncode == 2 and "not a run folder" in p.stderr


@pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None, reason="rl_zoo3 not installed")
def test_rl_zoo3_trains_from_the_shipped_config(tmp_path):
    p = run(["-m", "rl_zoo3.train", "--algo", "ppo", "--env", "LCEBalloonJump-v0",
             "--gym-packages", "lce_jump_env", "--conf-file", str(ROOT / "configs/ppo.yaml"),
             "-n", "256", "--eval-freq", "-1", "-f", str(tmp_path), "--seed", "0",
             "-params", "n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1"], cwd=tmp_path)
    assert list(tmp_path.glob("ppo/LCEBalloonJump-v0_*/LCEBalloonJump-v0.zip")), p.stdout
