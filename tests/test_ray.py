"""Sweeps, the benchmark and training searches on Ray: the results of a cluster equal the local
run bit for bit, a dead worker node costs only its chunks, and every Ray process talks over
loopback only.

Network rule: a Ray process here may talk only over loopback, and Ray binds to the machine's
interface address whatever ``--node-ip-address`` says. So the tests that start Ray run in a
network namespace with only ``lo`` (``unshare -n``; there Ray falls back to 127.0.0.1):
:func:`test_ray_tests_in_a_loopback_only_namespace` re-runs this file inside one with
``LCE_RAY_NETNS=1``, where the ``inside`` tests run and check that every node's address is
127.0.0.1. Where permitted, the inner run also gets its own PID namespace (``unshare -p -f
--mount-proc``): when it ends, however it ends, the kernel kills every process it left (a
killed inner pytest once left its two-node cluster running, its fixture's teardown never run). Where ``unshare`` is not permitted, or Ray is not installed, they are skipped with
the reason. The tests without Ray (errors, chunking) run everywhere.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lce_jump_env.analysis import sweeps as sw
from lce_jump_env.analysis.cache import _encode
from lce_jump_env.distributed import (ENV_VAR, DistributedError, LocalExecutor, ray_address,
                                      require_ray)

ROOT = Path(__file__).resolve().parent.parent
INSIDE = os.environ.get("LCE_RAY_NETNS") == "1"
HAVE_RAY = importlib.util.find_spec("ray") is not None
inside = pytest.mark.skipif(not INSIDE, reason="starts Ray: runs only inside the loopback-only "
                            "namespace (test_ray_tests_in_a_loopback_only_namespace)")
ST = sw.SweepSettings(t_end=1500.0, transient=900.0, keep=40)


def ray_command() -> str | None:
    """Ray's ``ray`` command: the one installed beside this interpreter (a venv's ``bin/``, which
    need not be on ``PATH``), else the one on ``PATH``; None when there is neither."""
    beside = Path(sys.executable).with_name("ray")
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which("ray")
VALUES = np.linspace(0.45, 0.55, 8)


def _encoded(runs) -> dict[str, np.ndarray]:
    return _encode([r for row in runs for r in row] if runs and isinstance(runs[0], list)
                      else runs)


def assert_bitwise_equal(a, b) -> None:
    ea, eb = _encoded(a), _encoded(b)
    assert ea.keys() == eb.keys()
    for k in ea:
        assert ea[k].dtype == eb[k].dtype and ea[k].shape == eb[k].shape, k
        if ea[k].dtype.kind == "f":  # NaN padding equal, everything else bit for bit
            assert np.array_equal(ea[k].view(np.uint64), eb[k].view(np.uint64)), k
        else:
            assert np.array_equal(ea[k], eb[k]), k


@pytest.fixture(scope="module")
def local_bifurcation():
    return sw.bifurcation("I", VALUES, starts=3, settings=ST, progress=False,
                          executor=LocalExecutor())


# ---------------------------------------------------------------------------- without Ray
def test_chunking_does_not_change_a_row():
    P = np.repeat(np.array([sw.as_params(None).replace(I=v).as_array() for v in VALUES[:4]]), 2,
                  axis=0)
    S = sw.perturbed_starts(P.shape[0], eps=1e-9)
    calls = []
    whole = sw.run_many(P, S, ST, block=64)
    small = sw.run_many(P, S, ST, block=3, progress=calls.append)
    assert calls == [3, 3, 2]  # the progress bar advances by finished chunk
    assert_bitwise_equal(whole, small)
    assert len({r.regime.label for r in whole}) > 1  # rows of different costs and regimes


def test_ray_address_from_the_flag_or_the_environment(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert ray_address(None) is None
    assert ray_address("local") == "local"
    monkeypatch.setenv(ENV_VAR, "10.1.2.3:6379")
    assert ray_address(None) == "10.1.2.3:6379"
    assert ray_address("local") == "local"  # the flag wins
    monkeypatch.setenv(ENV_VAR, " ")
    assert ray_address(None) is None


def test_missing_ray_names_the_extra(monkeypatch, capsys):
    from lce_jump_env.cli import main

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(DistributedError, match=r"pip install -e '\.\[ray\]'"):
        require_ray()
    argv = ["bifurcation", "--param", "I", "--start", "0.45", "--stop", "0.5", "--num", "2",
            "--t-end", "1000", "--transient", "500", "--no-cache", "--no-progress"]
    assert main(argv + ["--ray", "local"]) == 2
    assert "install the extra: pip install -e '.[ray]'" in capsys.readouterr().err
    monkeypatch.setenv(ENV_VAR, "local")  # the environment variable does the same
    assert main(argv) == 2
    assert "install the extra" in capsys.readouterr().err


@pytest.mark.skipif(not HAVE_RAY, reason="ray is not installed (pip install -e '.[ray]')")
def test_ray_command_is_found_beside_the_interpreter_without_path(monkeypatch):
    """A venv's python run by its full path, its ``bin/`` not on ``PATH``, still finds ``ray``
    (the two-node tests once failed there with ``FileNotFoundError``)."""
    beside = Path(sys.executable).with_name("ray")
    if not beside.is_file():
        pytest.skip(f"ray's command is not installed beside {sys.executable}")
    monkeypatch.setenv("PATH", "")
    assert ray_command() == str(beside)


@pytest.mark.skipif(not HAVE_RAY, reason="ray is not installed (pip install -e '.[ray]')")
def test_unreachable_cluster_is_a_clear_error(capsys):
    from lce_jump_env.cli import main

    with socket.socket() as s:  # a port nothing listens on (checked before Ray is started)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(["regime-map", "--x", "I", "0.45", "0.55", "2", "--y", "C0", "0.35", "0.45", "2",
                 "--t-end", "1000", "--transient", "500", "--no-cache", "--no-progress",
                 "--ray", f"127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err
    assert f"cannot reach a Ray cluster at '127.0.0.1:{port}'" in err


# ---------------------------------------------------------------------------- the namespace
#: a network namespace with only ``lo``, and its own PID namespace (nothing outlives the run)
UNSHARE_PID = ["unshare", "-n", "-p", "-f", "--mount-proc"]


def _unshare_works() -> str | None:
    """None if ``unshare -n`` with ``lo`` up works here, else why not."""
    try:
        r = subprocess.run(["unshare", "-n", "sh", "-c", "ip link set lo up"],
                           capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"unshare cannot run: {e}"
    if r.returncode != 0:
        return f"unshare -n is not permitted here ({r.stderr.strip() or r.returncode})"
    return None


def _unshare_cmd() -> list[str]:
    """``unshare`` with a PID namespace where that is permitted, else the network one only."""
    try:
        r = subprocess.run([*UNSHARE_PID, "sh", "-c", "ip link set lo up"],
                           capture_output=True, text=True, timeout=30)
        if r.returncode == 0:
            return UNSHARE_PID
    except (OSError, subprocess.TimeoutExpired):
        pass
    return ["unshare", "-n"]


def test_a_pid_namespace_leaves_no_process_behind():
    """What the runner relies on: a process the inner run leaves in the background, in its own
    session as the Ray nodes are, dies with the run in a PID namespace, and survives without."""
    if _unshare_works() or _unshare_cmd() != UNSHARE_PID:
        pytest.skip("unshare -n -p is not permitted here")

    def survivors(cmd: list[str]) -> list[str]:
        token = f"{1000 + np.random.default_rng().random():.9f}"  # names this test's sleeper
        r = subprocess.run([*cmd, "sh", "-c", f"setsid sleep {token} >/dev/null 2>&1 & sleep 0.3"],
                           capture_output=True, text=True, timeout=30)
        assert r.returncode == 0, r.stderr
        time.sleep(0.3)
        out = subprocess.run(["pgrep", "-f", f"^sleep {token}$"], capture_output=True, text=True)
        pids = out.stdout.split()
        for p in pids:
            os.kill(int(p), signal.SIGKILL)
        return pids

    assert survivors(["unshare", "-n"]) != []  # the leak the PID namespace stops
    assert survivors(UNSHARE_PID) == []


@pytest.mark.skipif(INSIDE, reason="this is the runner of the namespace")
def test_ray_tests_in_a_loopback_only_namespace(request):
    if not HAVE_RAY:
        pytest.skip("ray is not installed (pip install -e '.[ray]'): the Ray tests need it")
    why = _unshare_works()
    if why:
        pytest.skip(f"{why}: the Ray tests run only in a loopback-only network namespace")
    markexpr = request.config.getoption("markexpr") or ""
    me = Path(__file__).relative_to(ROOT).as_posix()  # node ids are relative to the root
    # no exec: sh stays the namespace's first process, which reaps what Ray orphans
    inner = (f"ip link set lo up && {sys.executable} -m pytest {me} -q -p no:cacheprovider "
             f"--rootdir {ROOT} -rA --deselect {me}::{request.node.name}"
             + (f" -m '{markexpr}'" if markexpr else ""))
    env = dict(os.environ, LCE_RAY_NETNS="1",
               PYTHONPATH=os.pathsep.join([str(ROOT)] + [p for p in os.environ.get(
                   "PYTHONPATH", "").split(os.pathsep) if p]))
    env.pop(ENV_VAR, None)
    r = subprocess.run([*_unshare_cmd(), "sh", "-c", inner], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=900)
    print(r.stdout[-6000:])
    assert r.returncode == 0, r.stdout[-6000:] + r.stderr[-3000:]
    summary = r.stdout.split("short test summary")[-1]
    assert " passed" in summary and "SKIPPED" not in summary  # inside, every Ray test ran


# ---------------------------------------------------------------------------- inside: Ray local
@inside
def test_loopback_only_namespace():
    names = sorted(name for _, name in socket.if_nameindex())
    assert names == ["lo"], names


@inside
def test_ray_local_bifurcation_equals_local_and_stops(tmp_path, local_bifurcation):
    import ray

    from lce_jump_env.distributed import ray_session

    with ray_session("local", num_cpus=2) as ex:
        assert {n["NodeManagerAddress"] for n in ray.nodes() if n["Alive"]} == {"127.0.0.1"}
        assert ex.cpus == 2
        res = sw.bifurcation("I", VALUES, starts=3, settings=ST, progress=False)
    assert not ray.is_initialized()  # shut down at the end of the run
    assert_bitwise_equal(res.runs, local_bifurcation.runs)


@inside
def test_ray_local_benchmark_equals_local(tmp_path):
    import json

    from agents.benchmark import main

    import ray

    def run(extra, name):
        out, cache = tmp_path / name, tmp_path / f"{name}.json"
        if (tmp_path / "local.json").is_file():  # the tuning (done here) but no cell: recomputed
            kept = {k: v for k, v in json.loads((tmp_path / "local.json").read_text()).items()
                    if not (isinstance(v, dict) and "episodes" in v)}
            cache.write_text(json.dumps(kept))
        argv = ["--cases", "period1_cycle", "--controllers", "uncontrolled", "best_constant",
                "delayed_feedback", "--seeds", "3", "--conditions", "nominal", "noise_1e-3",
                "--out", str(out), "--cache", str(cache)] + extra
        assert main(argv) == 0
        cells = json.loads(cache.read_text())
        return {k: v["episodes"] for k, v in cells.items()
                if isinstance(v, dict) and "episodes" in v}, out

    here, out_a = run([], "local")
    there, out_b = run(["--ray", "local"], "ray")
    assert not ray.is_initialized()
    assert len(here) == 6 and here == there  # every episode of every cell, field by field
    import csv

    def table(out):  # every column but the wall time
        return [{k: v for k, v in r.items() if k != "wall_s"}
                for r in csv.DictReader(open(out / "benchmark.csv"))]

    assert table(out_a) == table(out_b) and len(table(out_a)) == 6


# ---------------------------------------------------------------------------- inside: 2 nodes
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                ppid = int(open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _comm(pid: int) -> str:
    try:
        return open(f"/proc/{pid}/comm").read().strip()
    except OSError:
        return ""


class _Cluster:
    """A head and a worker node on 127.0.0.1, one CPU each, started with ``ray start --block``
    in their own sessions and stopped by their process ids."""

    def __init__(self):
        self.port = _free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.nodes: list[subprocess.Popen] = []
        self.pids: set[int] = set()
        # a dead node is noticed within a few seconds (defaults: about 15 s)
        env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", RAY_health_check_period_ms="1000",
                   RAY_health_check_timeout_ms="1000", RAY_health_check_failure_threshold="3")
        common = ["--num-cpus=1", "--block", "--disable-usage-stats"]
        ray = ray_command()
        if ray is None:
            pytest.skip(f"no `ray` command beside {sys.executable} or on PATH: the two-node tests "
                        f"start their nodes with it (pip install -e '.[ray]')")
        self._start([ray, "start", "--head", f"--port={self.port}", "--include-dashboard=false",
                     *common], env)
        self._wait_port()
        self._start([ray, "start", f"--address={self.address}", *common], env)

    def _start(self, cmd, env):
        p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
        self.nodes.append(p)
        self.pids.add(p.pid)

    def _wait_port(self, timeout=60.0):
        t0 = time.time()
        while time.time() - t0 < timeout:
            try:
                socket.create_connection(("127.0.0.1", self.port), 1.0).close()
                return
            except OSError:
                time.sleep(0.2)
        raise RuntimeError("the head node did not open its port")

    def track(self):
        for p in self.nodes:
            self.pids |= set(_descendants(p.pid))

    def busy_workers(self, node: int) -> list[int]:
        """Worker processes of node ``node`` running a chunk now (Ray titles a worker by its
        task, ``ray::_run_task``; idle ones ``ray::IDLE``)."""
        out = []
        for c in _descendants(self.nodes[node].pid):
            try:
                cmd = open(f"/proc/{c}/cmdline").read()
            except OSError:
                continue
            if cmd.startswith("ray::_run_task"):
                out.append(c)
        return out

    def worker_raylet(self) -> int:
        pids = [c for c in _descendants(self.nodes[1].pid) if _comm(c) == "raylet"]
        assert len(pids) == 1, pids
        return pids[0]

    def stop(self):
        self.track()
        for p in self.nodes:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.nodes:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                pass
        for pid in self.pids:  # whatever is left of what these nodes started
            try:
                os.kill(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass


@pytest.fixture(scope="module")
def cluster():
    if not INSIDE:
        pytest.skip("starts Ray: only inside the loopback-only namespace")
    import ray

    c = _Cluster()
    try:
        ray.init(address=c.address, include_dashboard=False, log_to_driver=False)
        t0 = time.time()
        while sum(n["Alive"] for n in ray.nodes()) < 2:
            assert time.time() - t0 < 60, "the worker node did not join"
            time.sleep(0.3)
        c.track()
        yield c
    finally:
        ray.shutdown()
        c.stop()


@inside
def test_two_nodes_on_loopback_only(cluster):
    import ray

    alive = [n for n in ray.nodes() if n["Alive"]]
    assert len(alive) == 2
    assert [n["NodeManagerAddress"] for n in alive] == ["127.0.0.1", "127.0.0.1"]
    assert ray.cluster_resources()["CPU"] == 2


@inside
def test_bifurcation_on_two_nodes_equals_local(cluster, local_bifurcation, tmp_path):
    import ray

    from lce_jump_env.distributed import RayExecutor

    ex = RayExecutor()
    assert ex.chunk_rows(24, 64) == 2  # small chunks: ~8 per CPU
    res = sw.bifurcation("I", VALUES, starts=3, settings=ST, progress=False, executor=ex,
                         cache_dir=tmp_path)
    assert_bitwise_equal(res.runs, local_bifurcation.runs)
    nodes = {n["NodeID"] for n in ray.nodes() if n["Alive"]}
    assert len(nodes) == 2
    files = sorted(p.name for p in next(tmp_path.iterdir()).glob("v_*.npz"))
    assert len(files) == VALUES.size  # every value cached as it finished
    again = sw.bifurcation("I", VALUES, starts=3, settings=ST, progress=False, cache_dir=tmp_path,
                           resume=True)  # the same cache, read back locally
    assert again.n_cached == VALUES.size
    assert_bitwise_equal(again.runs, local_bifurcation.runs)


@inside
def test_ctrl_c_on_the_driver_keeps_every_finished_chunk(cluster, local_bifurcation, tmp_path):
    from lce_jump_env.distributed import RayExecutor

    class Bar:  # Ctrl-C as soon as a chunk has come back that completes a value
        def update(self, k):
            if k and list(tmp_path.glob("*/v_*.npz")):
                raise KeyboardInterrupt

        def close(self):
            pass

    orig = sw._progress_bar
    sw._progress_bar = lambda *a, **k: Bar()
    try:
        res = sw.bifurcation("I", VALUES, starts=3, settings=ST, executor=RayExecutor(),
                             cache_dir=tmp_path)
    finally:
        sw._progress_bar = orig
    assert res.interrupted and 0 < res.values.size < VALUES.size
    cached = len(list(next(tmp_path.iterdir()).glob("v_*.npz")))
    assert cached == res.values.size  # every finished value is on disk
    again = sw.bifurcation("I", VALUES, starts=3, settings=ST, progress=False,
                           executor=RayExecutor(), cache_dir=tmp_path, resume=True)
    assert again.n_cached == cached and not again.interrupted
    assert_bitwise_equal(again.runs, local_bifurcation.runs)


# ---------------------------------------------------------------------------- inside: training
TINY = ["--algo", "ppo", "--env", "LCEBalloonJump-v0", "--timesteps", "512", "--n-envs", "2",
        "--eval-freq", "256", "--eval-episodes", "2", "--n-eval-envs", "2"]


@inside
def test_tune_search_two_trials_writes_its_block_and_resumes(cluster, tmp_path):
    """On the two nodes (one trial each at a time)."""
    import json

    import ray

    from agents.lib.config import load_config, read_yaml
    from agents.tune import SPACES, main

    out, best = tmp_path / "search", tmp_path / "ppo_tuned.yaml"
    argv = ["search", *TINY, "--trials", "2", "--out", str(out), "--yaml", str(best),
            "--ray", cluster.address]
    assert main(argv) == 0
    assert ray.is_initialized()  # the caller's connection, left as it was
    runs = sorted(p for p in (out / "runs").iterdir() if p.is_dir())
    assert len(runs) == 2 and all((r / "model.zip").is_file() for r in runs)  # own run folders
    summary = json.loads((out / "search.json").read_text())
    scores = [t["mean_reward"] for t in summary["trials"]]
    assert summary["best"]["mean_reward"] == max(scores)
    cfg = load_config(best, "ppo", "LCEBalloonJump-v0")  # a Zoo block agents.train reads
    for k in SPACES["ppo"]:
        assert cfg.algo_kwargs[k] == summary["best"][k]
    assert cfg.n_timesteps == 300_000  # the base block's, not the search's 512
    assert read_yaml(best)["LCEBalloonJump-v0"]["batch_size"] == 512
    assert main(argv) == 2  # the search exists: continue it with --resume, never overwrite
    stamps = {r: (r / "model.zip").stat().st_mtime_ns for r in runs}
    text = best.read_text()
    assert main(argv + ["--resume"]) == 0  # restored: both trials kept, nothing retrained
    assert {r: (r / "model.zip").stat().st_mtime_ns for r in runs} == stamps
    assert best.read_text().split("# Made by")[0] == text.split("# Made by")[0]


@inside
@pytest.mark.slow
def test_tune_search_resumes_after_ctrl_c(tmp_path):
    import json

    from agents.tune import main

    out, best = tmp_path / "search", tmp_path / "ppo_tuned.yaml"
    argv = ["search", *TINY, "--trials", "2", "--concurrent", "1", "--out", str(out), "--yaml",
            str(best), "--ray", "local"]
    p = subprocess.Popen([sys.executable, "-m", "agents.tune", *argv], cwd=ROOT,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.time()
        done = []
        while not done and time.time() - t0 < 300 and p.poll() is None:
            time.sleep(0.5)
            done = [m.parent for m in out.glob("runs/*/meta.json")
                    if json.loads(m.read_text()).get("status") == "completed"]
        assert done, "no trial finished"
        p.send_signal(signal.SIGINT)  # Ctrl-C on the driver, after the first trial
        assert p.wait(timeout=120) == 130, p.stderr.read()[-3000:]
    finally:
        if p.poll() is None:
            p.kill()
    assert not best.exists()  # no block from half a search
    stamp = (done[0] / "model.zip").stat().st_mtime_ns
    assert main(argv + ["--resume"]) == 0
    trials = json.loads((out / "search.json").read_text())["trials"]
    assert len(trials) == 2 and str(done[0]) in {t["run"] for t in trials}
    assert (done[0] / "model.zip").stat().st_mtime_ns == stamp  # the finished trial is kept
    assert best.is_file()


@inside
@pytest.mark.slow
def test_seeds_as_ray_tasks(cluster, tmp_path):
    import json

    from agents.tune import main

    out = tmp_path / "seeds"
    assert main(["seeds", *TINY, "--seeds", "3..4", "--out", str(out), "--ray",
                 cluster.address]) == 0
    runs = json.loads((out / "seeds.json").read_text())["runs"]
    assert [r["seed"] for r in runs] == [3, 4]
    for r in runs:
        meta = json.loads((Path(r["run"]) / "meta.json").read_text())
        assert meta["seed"] == r["seed"] and meta["status"] == "completed"
        assert np.isfinite(r["mean_reward"])
    assert main(["seeds", *TINY, "--seeds", "4..3"]) == 2


@inside
def test_a_dead_worker_node_costs_only_its_chunks(cluster, local_bifurcation, tmp_path):
    """Last in the file: the worker node does not come back."""
    import ray

    from lce_jump_env.distributed import RayExecutor

    ex = RayExecutor(max_retries=3)
    raylet = cluster.worker_raylet()
    # a warm worker on the worker node first (a fresh one imports numba and the kernels)
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    head = ray.get_runtime_context().get_node_id()
    other = next(n["NodeID"] for n in ray.nodes() if n["Alive"] and n["NodeID"] != head)
    warm = ray.remote(sw.run_many).options(
        num_cpus=1, scheduling_strategy=NodeAffinitySchedulingStrategy(other, soft=False))
    ray.get(warm.remote(sw.as_params(None).as_array()[None], sw.perturbed_starts(1), ST))
    done: list[int] = []
    busy: list[int] = []

    class Bar:  # the sweep's progress bar: kill the worker node after the first chunk, while
        # it runs one
        def update(self, n):
            if n:
                done.append(n)
            if len(done) == 1 and n:
                t0 = time.time()  # wait for a chunk in the middle of its run there, then kill
                while not busy and time.time() - t0 < 90:  # a fresh worker starts slowly
                    busy.extend(cluster.busy_workers(1))
                    time.sleep(0.05)
                os.kill(raylet, signal.SIGKILL)

        def close(self):
            pass

    orig = sw._progress_bar
    sw._progress_bar = lambda *a, **k: Bar()
    t0 = time.time()
    try:
        res = sw.bifurcation("I", VALUES, starts=3, settings=ST, executor=ex, cache_dir=tmp_path)
    finally:
        sw._progress_bar = orig
    wall = time.time() - t0
    assert busy, ("no task was running on the worker node when it was killed; its processes: "
                  + "; ".join(open(f"/proc/{c}/cmdline").read()[:50].replace("\0", " ")
                              for c in _descendants(cluster.nodes[1].pid)
                              if os.path.exists(f"/proc/{c}")))
    assert not res.interrupted and sum(done) == VALUES.size * 3, (res.interrupted, done)
    assert_bitwise_equal(res.runs, local_bifurcation.runs)
    t1 = time.time()
    while sum(n["Alive"] for n in ray.nodes()) != 1 and time.time() - t1 < 60:
        time.sleep(0.5)
    alive = sum(n["Alive"] for n in ray.nodes())
    assert alive == 1, f"{alive} nodes alive"  # the worker node is really gone
    assert len(list(next(tmp_path.iterdir()).glob("v_*.npz"))) == VALUES.size
    print(f"sweep with a killed worker node: {wall:.1f} s")

