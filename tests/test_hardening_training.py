"""Issue 27 (hardening, round 3): training runs and first contact. A tampered model file runs
no code, a killed save loses nothing, a killed run resumes from its checkpoints, runs never mix,
the run lock holds under concurrent tries, records are strict JSON, the configs read as numbers
in RL Zoo. Each test backs a row of docs/hardening.md ("Round 3: training runs")."""

from __future__ import annotations

import base64
import json
import os
import pickle
import re
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parent.parent
#: a run's tiny settings: 2 envs of 128 steps, so 256 steps per rollout
TINY = ["--n-envs", "2", "--no-progress-bar", "--eval-episodes", "1", "--n-eval-envs", "1"]


def _strict(text: str):
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c} in JSON"))


class _Exploit:
    """Unpickling this runs ``open(marker, "w")``: what a crafted pickle can do."""

    def __init__(self, marker: str):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _payload(marker: Path) -> dict:
    return {":type:": "<class 'stable_baselines3.common.utils.FloatSchedule'>",
            ":serialized:": base64.b64encode(pickle.dumps(_Exploit(str(marker)))).decode()}


def _tamper(zip_path: Path, fields: dict) -> None:
    """Rewrite the ``data`` JSON of the SB3 file ``zip_path`` with ``fields`` set."""
    with zipfile.ZipFile(zip_path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    data = json.loads(members["data"])
    data.update(fields)
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(zip_path, "w") as z:
        for n, b in members.items():
            z.writestr(n, b)


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    """A finished tiny PPO run (256 steps) with its best model, evaluations and checkpoints."""
    from agents.train import main

    d = tmp_path_factory.mktemp("runs") / "ppo"
    assert main(["--algo", "ppo", "--total-timesteps", "64", "--run-dir", str(d), "--eval-freq",
                 "256", "--checkpoint-freq", "128", *TINY]) == 0
    return d


def _copy(run: Path, tmp_path: Path) -> Path:
    d = tmp_path / "run"
    shutil.copytree(run, d)
    return d


# ---------------------------------------------------------------- 1: no unpickling on load
def test_resume_of_a_tampered_model_zip_runs_no_code(ppo_run, tmp_path, capsys):
    from agents.train import main

    d = _copy(ppo_run, tmp_path)
    marker = tmp_path / "pwned"
    _tamper(d / "model.zip", {"lr_schedule": _payload(marker), "learning_rate": _payload(marker),
                              "clip_range": _payload(marker)})
    assert main(["--resume", str(d), "--total-timesteps", "512", "--eval-freq", "100000",
                 *TINY]) == 0
    assert not marker.exists()
    from stable_baselines3 import PPO

    m = PPO.load(d / "model.zip", device="cpu")  # what was saved: the config's values, rebuilt
    assert m.num_timesteps == 512 and m.learning_rate == 3.0e-4 and m.clip_range(1.0) == 0.2


def test_resume_refuses_a_model_zip_with_an_unknown_pickled_field(ppo_run, tmp_path, capsys):
    from agents.train import main

    d = _copy(ppo_run, tmp_path)
    marker = tmp_path / "pwned"
    _tamper(d / "model.zip", {"surprise": _payload(marker)})
    before = (d / "model.zip").read_bytes()
    assert main(["--resume", str(d), "--total-timesteps", "512", *TINY]) == 2
    err = capsys.readouterr().err
    assert "['surprise']" in err and "pickled" in err and "--trust-pickle" in err
    assert "Traceback" not in err and err.count("\n") == 1
    assert not marker.exists() and (d / "model.zip").read_bytes() == before


def test_resume_of_a_model_of_another_shape_is_a_clear_error(ppo_run, tmp_path, capsys):
    from agents.train import main

    d = _copy(ppo_run, tmp_path)
    with zipfile.ZipFile(d / "model.zip") as z:
        kw = json.loads(z.read("data"))["policy_kwargs"]
    _tamper(d / "model.zip", {"policy_kwargs": {**kw, "net_arch": [32, 32]}})  # weights: 64
    assert main(["--resume", str(d), "--total-timesteps", "512", *TINY]) == 2
    err = capsys.readouterr().err
    assert "does not load into a PPO of the run's config and env" in err and err.count("\n") == 1


def test_export_of_a_tampered_best_model_runs_no_code(ppo_run, tmp_path):
    from agents.train import main

    d = _copy(ppo_run, tmp_path)
    marker = tmp_path / "pwned"
    _tamper(d / "best" / "best_model.zip", {"lr_schedule": _payload(marker),
                                            "policy_class": _payload(marker)})
    out = tmp_path / "exported"
    assert main(["--resume", str(d), "--total-timesteps", "512", "--eval-freq", "100000",
                 "--export", str(out), *TINY]) == 0
    assert not marker.exists() and (out / "model.zip").is_file()
    with zipfile.ZipFile(out / "model.zip") as z:  # saved again: no path of this machine
        assert json.loads(z.read("data"))["tensorboard_log"] is None


def test_safe_load_resumes_bit_for_bit_as_sb3_load(ppo_run, tmp_path, monkeypatch):
    """Rebuilding the pickled fields from the config changes no number of the training."""
    import torch
    from stable_baselines3 import PPO

    from agents.lib import training
    from agents.train import main

    a, b = _copy(ppo_run, tmp_path / "a"), _copy(ppo_run, tmp_path / "b")
    args = ["--total-timesteps", "512", "--eval-freq", "100000", *TINY]
    assert main(["--resume", str(a), *args]) == 0
    monkeypatch.setattr(training, "load_model", lambda cls, path, cfg, env, trust=False, **kw:
                        cls.load(str(path), env=env, device="cpu", **kw))  # SB3's own unpickling
    assert main(["--resume", str(b), *args]) == 0
    ma, mb = (PPO.load(p / "model.zip", device="cpu") for p in (a, b))
    sa, sb = ma.policy.state_dict(), mb.policy.state_dict()
    assert ma.num_timesteps == mb.num_timesteps == 512
    assert all(torch.equal(sa[k], sb[k]) for k in sa)


# ---------------------------------------------------------------- 8: a killed save loses nothing
_KILL_IN_SAVE = """
import os, sys, time, torch
real = torch.save
def save_then_hang(obj, f, *a, **k):  # the first tensor file of the model zip, then wait
    real(obj, f, *a, **k)
    open({marker!r}, "w").close()
    time.sleep(600)
torch.save = save_then_hang
from agents.train import main
sys.exit(main({argv!r}))
"""


def test_sigkill_during_the_end_of_segment_save_keeps_the_previous_run(ppo_run, tmp_path,
                                                                      capsys):
    from agents.train import main

    d = _copy(ppo_run, tmp_path)
    names = ("model.zip", "vecnormalize.npz", "meta.json", "config.yaml")
    before = {n: (d / n).read_bytes() for n in names}
    marker = tmp_path / "in_save"
    argv = ["--resume", str(d), "--total-timesteps", "512", "--eval-freq", "100000",
            "--checkpoint-freq", "100000", *TINY]
    p = subprocess.Popen([sys.executable, "-c", _KILL_IN_SAVE.format(marker=str(marker),
                                                                     argv=argv)],
                         cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        t0 = time.time()
        while not marker.exists():
            assert p.poll() is None, p.stderr.read().decode()[-2000:]
            assert time.time() - t0 < 120, "the save never started"
            time.sleep(0.05)
        p.send_signal(signal.SIGKILL)  # in the middle of writing the new model.zip
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == -signal.SIGKILL
    partial = [q.name for q in d.glob(".model.zip.*.partial")]
    assert partial, "the kill did not land in the model's write"
    for n in names[:3]:  # the segment's save had begun: the old files are whole and unchanged
        assert (d / n).read_bytes() == before[n], n
    assert (d / "train.lock").exists()  # left by the killed process: taken over below
    assert main(["--resume", str(d), "--total-timesteps", "512", "--eval-freq", "100000",
                 *TINY]) == 0
    err = capsys.readouterr().err
    assert "stale lock" in err and f"removed {partial[0]}" in err
    assert not list(d.glob(".*.partial"))
    meta = _strict((d / "meta.json").read_text())
    assert [s["from_steps"] for s in meta["segments"]] == [0, 256] and meta["num_timesteps"] == 512


def test_every_file_a_run_writes_is_replaced_whole(ppo_run, tmp_path, monkeypatch):
    """Each file of the run folder but the append-only logs goes through atomic_write."""
    from agents.lib import callbacks, provenance, training
    from agents.train import main

    written: list[Path] = []
    real = provenance.atomic_write

    def spy(path, mode="wb"):
        written.append(Path(path))
        return real(path, mode)

    for mod in (callbacks, training):
        monkeypatch.setattr(mod, "atomic_write", spy)
    d = _copy(ppo_run, tmp_path)
    out = tmp_path / "exported"
    assert main(["--resume", str(d), "--total-timesteps", "512", "--eval-freq", "256",
                 "--checkpoint-freq", "256", "--export", str(out), *TINY]) == 0
    appended = {"monitor.csv", "eval/chaos_metrics.jsonl"}  # a line at a time
    new = {p.relative_to(d).as_posix() for p in written if d in p.parents}
    for p in d.rglob("*"):
        name = p.relative_to(d).as_posix()
        if p.is_file() and name not in appended | new and not name.startswith("tb/"):
            assert p.read_bytes() == (ppo_run / name).read_bytes(), name  # the first run's
    assert {"model.zip", "vecnormalize.npz", "meta.json", "config.yaml", "command.txt",
            "eval/evaluations.npz", "checkpoints/model_512_steps.zip",
            "checkpoints/model_vecnormalize_512_steps.npz"} <= new
    assert {p.name for p in written if out in p.parents} == {p.name for p in out.iterdir()}
    # the resumed run's evaluations go on from the first run's, and its best must beat theirs
    with np.load(d / "eval" / "evaluations.npz", allow_pickle=False) as z:
        assert z["timesteps"].tolist() == [256, 512]
        first, second = z["results"].mean(axis=1)
    assert ("best/best_model.zip" in new) == (second > first)


# ---------------------------------------------------------------- 9: resume from checkpoints
_KILL_AFTER_CHECKPOINTS = """
import os, signal, sys
from agents.lib import callbacks
real = callbacks.RunCheckpointCallback._on_step
def step(self):
    go = real(self)
    if len(list(self.save_dir.glob("model_*_steps.zip"))) == 2:
        os.kill(os.getpid(), signal.SIGKILL)  # before the first end-of-segment save
    return go
callbacks.RunCheckpointCallback._on_step = step
from agents.train import main
sys.exit(main({argv!r}))
"""


def test_run_killed_before_its_first_save_resumes_from_its_newest_checkpoint(tmp_path, capsys):
    from lce_jump_env.control.normalizer import read_stats
    from agents.train import main

    d = tmp_path / "run"
    argv = ["--algo", "ppo", "--total-timesteps", "100000", "--run-dir", str(d),
            "--eval-freq", "100000", "--checkpoint-freq", "128", *TINY]
    p = subprocess.run([sys.executable, "-c", _KILL_AFTER_CHECKPOINTS.format(argv=argv)],
                       cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == -signal.SIGKILL, p.stderr[-2000:]
    assert not (d / "model.zip").exists() and not (d / "meta.json").exists()
    ck = d / "checkpoints"
    assert sorted(q.name for q in ck.iterdir()) == [
        "model_128_steps.zip", "model_256_steps.zip", "model_vecnormalize_128_steps.npz",
        "model_vecnormalize_256_steps.npz"]  # the normalisers as data, no pickle
    for n in (128, 256):
        read_stats(ck / f"model_vecnormalize_{n}_steps.npz")  # loads with allow_pickle=False
    # a newer checkpoint without its normaliser is not complete, and is passed over
    shutil.copy(ck / "model_256_steps.zip", ck / "model_384_steps.zip")
    assert main(["--resume", str(d), "--total-timesteps", "512", "--eval-freq", "100000",
                 *TINY]) == 0
    err = capsys.readouterr().err
    assert "resuming from the newest complete checkpoint, checkpoints/model_256_steps.zip " \
           "(256 steps)" in err
    meta = _strict((d / "meta.json").read_text())
    assert meta["segments"][0]["from_steps"] == 256 and meta["num_timesteps"] == 512
    assert meta["segments"][0]["resumed_from"] == "checkpoints/model_256_steps.zip"


def test_resume_with_nothing_to_continue_from_is_a_clear_error(ppo_run, tmp_path, capsys):
    from agents.train import main

    d = _copy(ppo_run, tmp_path)
    (d / "model.zip").write_bytes(b"PK\x03\x04 cut short")
    shutil.rmtree(d / "checkpoints")
    assert main(["--resume", str(d), *TINY]) == 2
    err = capsys.readouterr().err
    assert "a damaged model.zip and no complete checkpoint" in err and err.count("\n") == 1


# ---------------------------------------------------------------- 10: runs never mix
def test_fresh_run_into_the_folder_of_a_killed_run_is_refused(ppo_run, tmp_path, capsys):
    from agents.train import main

    d = _copy(ppo_run, tmp_path)
    (d / "model.zip").unlink()  # as a run killed before its first save leaves it
    (d / "meta.json").unlink()
    before = {p: p.read_bytes() for p in d.rglob("*") if p.is_file()}
    out = tmp_path / "exported"
    assert main(["--algo", "ppo", "--total-timesteps", "64", "--run-dir", str(d), "--export",
                 str(out), *TINY]) == 2
    err = capsys.readouterr().err
    assert "holds another run (config.yaml, command.txt" in err and f"--resume {d}" in err
    assert {p: p.read_bytes() for p in d.rglob("*") if p.is_file()} == before  # nothing touched
    assert not out.exists()


def test_export_over_an_earlier_export_keeps_nothing_of_it(ppo_run, tmp_path, capsys):
    from agents.train import main

    d = _copy(ppo_run, tmp_path)
    shutil.rmtree(d / "eval")  # this run has no evaluations (and so writes none below)
    out = tmp_path / "exported"
    out.mkdir()
    for name in ("evaluations.npz", "chaos_metrics.jsonl", "README.md"):
        (out / name).write_text("of an earlier run")
    assert main(["--resume", str(d), "--total-timesteps", "512", "--eval-freq", "100000",
                 "--export", str(out), *TINY]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "README.md", "command.txt", "config.yaml", "meta.json", "model.zip", "source.txt",
        "vecnormalize.npz"]  # the earlier run's records are gone; a model card stays
    assert "removed" in capsys.readouterr().err


# ---------------------------------------------------------------- 11: the run lock
def _try_lock(folder: str, i: int, rounds: int, start, tried, done, held) -> None:
    """A forked process's tries; each ``os.open`` is followed by a pause, as when the process is
    preempted there, so that the tries overlap in every step of taking the lock."""
    from agents.lib.runlock import RunLock, RunLockedError

    real_open = os.open

    def open_then_pause(*args, **kwargs):
        fd = real_open(*args, **kwargs)
        time.sleep(0.002)
        return fd

    os.open = open_then_pause  # in this forked process only
    for _ in range(rounds):
        start.wait()
        lock = RunLock(folder)
        try:
            lock.acquire()
            held[i] = 1
        except RunLockedError:
            held[i] = 0
        tried.wait()
        lock.release()
        done.wait()


def test_run_lock_has_one_holder_under_simultaneous_tries(tmp_path):
    import multiprocessing as mp

    from agents.lib.runlock import LOCK_NAME

    n, rounds = 8, 24
    ctx = mp.get_context("fork")
    start, tried, done = (ctx.Barrier(n + 1) for _ in range(3))
    held = ctx.Array("i", n)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    procs = [ctx.Process(target=_try_lock, args=(str(tmp_path), i, rounds, start, tried, done,
                                                 held)) for i in range(n)]
    for p in procs:
        p.start()
    holders = []
    try:
        for r in range(rounds):
            if r % 2:  # every other round starts from a stale lock (its pid no longer runs)
                (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": int(dead), "start": -1}))
            start.wait(timeout=60)
            tried.wait(timeout=60)
            holders.append(sum(held))
            done.wait(timeout=60)
    finally:
        for p in procs:
            p.join(timeout=30)
            if p.is_alive():
                p.kill()
    assert holders == [1] * rounds, holders  # 192 tries, one holder every time
    assert not (tmp_path / LOCK_NAME).exists()


def test_run_lock_names_its_holder_by_more_than_a_pid(tmp_path, capsys):
    from agents.lib.runlock import LOCK_NAME, RunLock, RunLockedError, process_start

    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        start = process_start(other.pid)
        if start is None:
            pytest.skip("no /proc: the holder is known by its pid only")
        lock = tmp_path / LOCK_NAME
        lock.write_text(json.dumps({"pid": other.pid, "start": start}))
        with pytest.raises(RunLockedError, match=f"pid {other.pid}, lock file"):
            RunLock(tmp_path).acquire()
        # the same pid started at another time: the lock's process is gone, the pid reused
        lock.write_text(json.dumps({"pid": other.pid, "start": start - 1}))
        with RunLock(tmp_path) as held:
            assert "is now another process" in capsys.readouterr().err
            assert json.loads(lock.read_text())["token"] == held.holder["token"]
        # another machine's lock cannot be judged from here: refused, with what to do
        lock.write_text(json.dumps({"pid": other.pid, "host": "elsewhere"}))
        with pytest.raises(RunLockedError, match=f"on host 'elsewhere'.*delete {re.escape(str(lock))}"):
            RunLock(tmp_path).acquire()
    finally:
        other.kill()
        other.wait()


# ---------------------------------------------------------------- 12: strict JSON
def test_shipped_records_are_strict_json():
    p = subprocess.run(["git", "ls-files", "lce_jump_env/models"], cwd=ROOT, capture_output=True,
                       text=True)
    listed = [ROOT / f for f in p.stdout.split()] if p.returncode == 0 else \
        list((ROOT / "lce_jump_env" / "models").rglob("*"))  # not a git checkout: what is there
    files = sorted(f for f in listed if f.suffix in (".json", ".jsonl"))
    assert len(files) > 20
    for f in files:
        lines = f.read_text().splitlines() if f.suffix == ".jsonl" else [f.read_text()]
        for line in lines:
            if line.strip():
                _strict(line)


def test_a_run_with_old_bare_nan_records_exports_strict_json(ppo_run, tmp_path):
    from agents.train import main

    d = _copy(ppo_run, tmp_path)
    meta = json.loads((d / "meta.json").read_text())
    meta["last_eval"] = {"returns_to_stabilise": float("nan")}
    (d / "meta.json").write_text(json.dumps(meta))  # bare NaN, as the writer before the fix did
    with open(d / "eval" / "chaos_metrics.jsonl", "a") as f:
        f.write(json.dumps({"timesteps": 1, "returns_to_stabilise": float("nan")}) + "\n")
    assert "NaN" in (d / "meta.json").read_text()
    out = tmp_path / "exported"
    assert main(["--resume", str(d), "--total-timesteps", "512", "--eval-freq", "100000",
                 "--export", str(out), *TINY]) == 0
    for f in (d / "meta.json", out / "meta.json"):
        _strict(f.read_text())
    rows = [_strict(line) for line in (out / "chaos_metrics.jsonl").read_text().splitlines()]
    assert {"timesteps": 1, "returns_to_stabilise": None} in rows


def test_round_based_run_finished_on_reopening_writes_strict_json(tmp_path):
    """agents.fvi/fqi/tabulate mark a run killed after its last round finished when reopened."""
    from dataclasses import dataclass

    from agents.lib.settings import open_run

    @dataclass(frozen=True)
    class Cfg:
        rounds: int = 1

    (tmp_path / "meta.json").write_text(json.dumps({"rounds": [{"eval_success": float("nan")}]}))
    _, _, mpath, meta = open_run(Cfg(), tmp_path)
    assert meta["status"] == "finished"
    assert _strict(mpath.read_text())["best_eval_success"] is None


# ---------------------------------------------------------------- 17: configs RL Zoo reads
_ZOO_READ = """
import contextlib, io, json, sys, types, yaml
from rl_zoo3.exp_manager import ExperimentManager
out = {}
for path in sys.argv[1:]:
    out[path] = {}
    for env in yaml.safe_load(open(path)):
        me = types.SimpleNamespace(config=path, env_name=types.SimpleNamespace(gym_id=env),
                                   _is_atari=False, storage=None, study_name=None, trial_id=None,
                                   custom_hyperparams=None, env_kwargs={})
        with contextlib.redirect_stdout(io.StringIO()):  # RL Zoo's own reading of the block
            hp, _ = ExperimentManager.read_hyperparameters(me)
        out[path][env] = {k: [type(v).__name__, str(v)] for k, v in hp.items()}
        int(hp["n_timesteps"])  # what RL Zoo does next (ValueError for '3.0e5')
print(json.dumps(out))
"""


def _zoo_configs() -> list[Path]:
    """The configs in the RL Zoo layout (the fitted-iteration configs are flat)."""
    import yaml

    return [p for p in sorted((ROOT / "configs").glob("*.yaml"))
            if all(isinstance(b, dict) and "n_timesteps" in b
                   for b in yaml.safe_load(p.read_text()).values())]


def test_every_config_reads_as_numbers_in_yaml_1_1():
    """Every number of every config is a number to PyYAML (so to RL Zoo), not a string."""
    import yaml

    from agents.lib.config import yaml11_strings

    for p in sorted((ROOT / "configs").glob("*.yaml")):
        assert yaml11_strings(yaml.safe_load(p.read_text())) == [], p.name


def test_rl_zoo_reads_every_shipped_config_with_numeric_types():
    import importlib.util

    if importlib.util.find_spec("rl_zoo3") is None:
        pytest.skip("rl_zoo3 not installed (pip install -e '.[zoo]')")
    files = _zoo_configs()
    assert len(files) >= 10
    p = subprocess.run([sys.executable, "-c", _ZOO_READ, *map(str, files)], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    for path, blocks in json.loads(p.stdout).items():
        for env, hp in blocks.items():
            assert hp["n_timesteps"][0] == "int", (path, env)
            for k, (kind, value) in hp.items():
                if kind == "str":  # a name, or RL Zoo's lin_<x> schedule; never a number
                    assert not re.fullmatch(r"[-+.\deE]+", value), (path, env, k, value)


def test_readme_zoo_command_starts_training_as_written(tmp_path):
    """The README's command, word for word, gets past RL Zoo's setup (which read
    ``n_timesteps: 3.0e5`` as a string and crashed) to its first rollout; stopped there."""
    import importlib.util

    if importlib.util.find_spec("rl_zoo3") is None:
        pytest.skip("rl_zoo3 not installed (pip install -e '.[zoo]')")
    readme = (ROOT / "README.md").read_text()  # the command on a line of its own, or inline
    cmd = re.search(r"^(python -m rl_zoo3\.train [^\n`#]*)", readme, re.M).group(1).split()
    assert "-n" not in cmd and "--conf-file" in cmd
    (tmp_path / "configs").symlink_to(ROOT / "configs")  # the command's relative path; logs/ here
    p = subprocess.Popen([sys.executable, "-u", *cmd[1:]], cwd=tmp_path, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True,
                         env=dict(os.environ, PYTHONPATH=str(ROOT)))
    lines = []
    try:
        for line in p.stdout:
            lines.append(line)
            if line.startswith("Log path:"):  # hyperparameters, envs and model made: learn() next
                break
    finally:
        p.kill()
        p.wait()
    out = "".join(lines)
    assert "Log path:" in out and "Traceback" not in out, out[-3000:]
    assert "('n_timesteps', 300000)" in out


def test_config_loader_reads_yaml11_strings_with_a_warning(tmp_path, capsys):
    from agents.lib.config import ConfigWarning, load_config
    from agents.train import main

    cfg = tmp_path / "c.yaml"
    cfg.write_text("LCEBalloonJump-v0:\n  n_timesteps: 3.0e5\n  learning_rate: 3e-4\n")
    with pytest.warns(ConfigWarning, match=r"n_timesteps: '3.0e5', learning_rate: '3e-4' read as "
                                           r"numbers.*RL Zoo fails.*3\.0e\+5.*300000"):
        c = load_config(cfg, "ppo", "LCEBalloonJump-v0")
    assert c.n_timesteps == 300000 and c.algo_kwargs["learning_rate"] == 3e-4
    cfg.write_text("LCEBalloonJump-v0:\n  n_timesteps: 1e2\n  policy: NoSuchPolicy\n")
    assert main(["--algo", "ppo", "--config", str(cfg), "--run-dir", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("warning: ") and "n_timesteps: '1e2'" in err[0]
    assert "ConfigWarning" not in "\n".join(err)  # one line, not the warnings module's two


def test_the_round_based_trainers_replace_their_files_whole():
    """fvi, fqi, tabulate, distill and imitate write their run folders through the helpers of
    agents.lib.provenance (atomic_write, write_json, save_torch, save_npz): no file of theirs is
    written in place, where a kill would leave it cut short."""
    import re

    direct = re.compile(r"\.write_text\(|\bnp\.savez(_compressed)?\(|\btorch\.save\(|open\([^)]*['\"]w")
    files = [ROOT / "agents" / f"{m}.py" for m in ("fvi", "fqi", "tabulate", "distill", "imitate")]
    files += [ROOT / "agents" / "lib" / f"{m}.py" for m in ("rounds", "settings")]
    bad = [f"{f.relative_to(ROOT)}:{i}: {line.strip()}" for f in files
           for i, line in enumerate(f.read_text().splitlines(), 1) if direct.search(line)]
    assert not bad, "\n".join(bad)
