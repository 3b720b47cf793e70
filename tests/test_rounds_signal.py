"""A SIGTERM ends a round-based run as Ctrl-C does (agents.lib.rounds): the finished rounds kept,
the status and the best score written (before, a killed run kept its rounds only)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: a run of 50 rounds of 0.2 s, each scoring its number mod 3, that marks its second round
SCRIPT = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from agents.lib.rounds import Rounds

    out = Path(sys.argv[1])
    runner = Rounds({"rounds": [], "wall_seconds_total": 0.0}, out / "meta.json", 50, desc="t",
                    score="eval", best_name="best_eval", progress=False)

    def one(rnd):
        if rnd == 2:
            (out / "started").write_text("2")
        time.sleep(0.2)
        runner.improves(float(rnd % 3))
        return {"eval": float(rnd % 3)}, {}

    meta = runner.run(one)
    print(meta["status"])
    sys.exit(0 if meta["status"] == "finished" else 130)
""")


@pytest.mark.nojit
@pytest.mark.skipif(not hasattr(signal, "SIGTERM") or os.name == "nt", reason="POSIX signals")
def test_a_sigterm_writes_the_status_and_the_best_score(tmp_path):
    (tmp_path / "run.py").write_text(SCRIPT)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, str(tmp_path / "run.py"), str(tmp_path)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.time()
        while not (tmp_path / "started").exists():
            assert proc.poll() is None, proc.communicate()
            assert time.time() - t0 < 120, "the run did not reach its third round"
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err  # the script's own exit: the handler ran, no kill
    assert out.strip() == "interrupted"
    meta = json.loads((tmp_path / "meta.json").read_text())
    n = len(meta["rounds"])
    assert meta["status"] == "interrupted" and 2 <= n < 50
    assert [r["round"] for r in meta["rounds"]] == list(range(n))
    assert meta["best_eval"] == max(r["eval"] for r in meta["rounds"]) >= 1.0
    assert meta["wall_seconds_total"] >= 0.2 * n


@pytest.mark.nojit
def test_the_handler_before_the_run_is_restored(tmp_path):
    from agents.lib.rounds import Rounds

    def mine(signum, frame):
        pass

    before = signal.signal(signal.SIGTERM, mine)
    try:
        seen = []
        Rounds({"rounds": [], "wall_seconds_total": 0.0}, tmp_path / "meta.json", 1, desc="t",
               score="eval", best_name="best", progress=False).run(
            lambda rnd: (seen.append(signal.getsignal(signal.SIGTERM)), ({"eval": 1.0}, {}))[1])
        assert seen and seen[0] is not mine  # the run's handler inside
        assert signal.getsignal(signal.SIGTERM) is mine
    finally:
        signal.signal(signal.SIGTERM, before)
