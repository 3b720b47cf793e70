"""``lce-jump warmup`` and ``lce-jump cold-start``: the one-time compile of the numba kernels.

``lce-jump warmup`` compiles the kernels that the env, the vector env and ``lce-jump simulate``
call into numba's cache (what their first call would do, and print), so that every later process
loads them: run it once after installing.

``lce-jump cold-start`` (also ``python -m lce_jump_env.cli.cold_start``) measures what a first
run costs. Each case runs in a fresh Python subprocess with a private ``NUMBA_CACHE_DIR``: cold
(the directory emptied before each run) and warm (filled by the cold runs); the table gives the
median wall time of ``--runs`` runs of each, and whether the compile message was printed. Cases:

* ``env``: ``gym.make``, ``reset``, one ``step`` of the single env;
* ``async``: the same with ``gym.make_vec(..., num_envs=2, vectorization_mode="async")``;
* ``simulate``: ``lce-jump simulate`` (the quick start), as ``python -m lce_jump_env.cli``.

The times include starting Python and importing the package. The CPU time (of the case's
processes together, from ``getrusage``) is the steadier figure on a loaded machine; the load
average is printed with the table.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ENV_ID = "LCEBalloonJump-v0"

_ENV = ("import gymnasium as gym, lce_jump_env\n"
        f"e = gym.make({ENV_ID!r})\n"
        "e.reset(seed=0)\n"
        "e.step(e.action_space.sample())\n")
_ASYNC = ("import gymnasium as gym, lce_jump_env\n"
          f"v = gym.make_vec({ENV_ID!r}, num_envs=2, vectorization_mode='async')\n"
          "v.reset(seed=0)\n"
          "v.step(v.action_space.sample())\n"
          "v.close()\n")
#: case -> (the row's label, the command after the Python executable)
CASES = {
    "env": ("single env: make, reset, first step", ["-c", _ENV]),
    "async": ("async vector env of 2: make_vec, reset, first step", ["-c", _ASYNC]),
    "simulate": ("lce-jump simulate", ["-m", "lce_jump_env.cli", "simulate"]),
}
#: the start of the line that the kernels print on stderr when they compile
MESSAGE_START = "lce_jump_env: compiling"


def warm_up(simulate: bool = True, vector: bool = True) -> None:
    """Compile (or load from numba's cache) the kernels of the single env's reset and step, of
    the vector env's step (``vector``) and of ``lce-jump simulate`` (``simulate``)."""
    import gymnasium as gym

    import lce_jump_env  # noqa: F401 - registers the envs

    env = gym.make(ENV_ID)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()
    if vector:
        venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point")
        venv.reset(seed=0)
        venv.step(venv.action_space.sample())
        venv.close()
    if simulate:
        from . import main

        with contextlib.redirect_stdout(io.StringIO()):
            main(["simulate", "--t-end", "20"])


def cmd_warmup(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    warm_up()
    print(f"lce-jump warmup: the kernels are in numba's cache ({time.perf_counter() - t0:.1f} s)")
    return 0


def _children_cpu() -> float:
    try:
        import resource
    except ImportError:  # pragma: no cover - not on every platform
        return math.nan
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def run_case(case: str, cache_dir: Path, root: Path) -> tuple[float, float, bool]:
    """Wall time and CPU time (its processes together) of one run of ``case`` in a fresh
    subprocess, and whether it printed the compile message; the cache is ``cache_dir``, the
    package is imported from ``root``."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    env["PYTHONPATH"] = os.pathsep.join([str(root)] + [p for p in [os.environ.get("PYTHONPATH")] if p])
    t0, c0 = time.perf_counter(), _children_cpu()
    res = subprocess.run([sys.executable, *CASES[case][1]], env=env, cwd=root,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    dt, cpu = time.perf_counter() - t0, _children_cpu() - c0
    if res.returncode != 0:
        raise RuntimeError(f"cold-start case {case!r} failed:\n{res.stderr}")
    return dt, cpu, MESSAGE_START in res.stderr


def _load() -> str:
    try:
        return "load average " + ", ".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "load average unknown"


def measure(cases: list[str], runs: int, root: Path) -> list[dict]:
    """Cold and warm times (median of ``runs``) of every case, printed as they come."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="lce_jump_cold_start_") as tmp:
        cache = Path(tmp) / "numba_cache"
        for case in cases:
            cold, warm, cold_cpu, warm_cpu, msg_cold, msg_warm = [], [], [], [], [], []
            for _ in range(runs):
                shutil.rmtree(cache, ignore_errors=True)
                cache.mkdir()
                dt, cpu, msg = run_case(case, cache, root)
                cold.append(dt)
                cold_cpu.append(cpu)
                msg_cold.append(msg)
            for _ in range(runs):
                dt, cpu, msg = run_case(case, cache, root)
                warm.append(dt)
                warm_cpu.append(cpu)
                msg_warm.append(msg)
            row = dict(case=case, label=CASES[case][0], cold=statistics.median(cold),
                       warm=statistics.median(warm), cold_cpu=statistics.median(cold_cpu),
                       warm_cpu=statistics.median(warm_cpu), cold_runs=cold, warm_runs=warm,
                       message_cold=all(msg_cold), message_warm=any(msg_warm))
            print(f"  {case}: cold {' '.join(f'{x:.1f}' for x in cold)} s, warm "
                  f"{' '.join(f'{x:.1f}' for x in warm)} s ({_load()})", file=sys.stderr)
            rows.append(row)
    return rows


def format_table(rows: list[dict], runs: int) -> str:
    lines = [f"| first run (median of {runs}) | cold cache, wall s | warm cache, wall s | "
             "cold, CPU s | warm, CPU s | cold runs, wall s | compile message cold / warm |",
             "|---|---:|---:|---:|---:|---|---|"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['cold']:.1f} | {r['warm']:.1f} | "
                     f"{r['cold_cpu']:.1f} | {r['warm_cpu']:.1f} | "
                     f"{' '.join(f'{x:.1f}' for x in r['cold_runs'])} | "
                     f"{'yes' if r['message_cold'] else 'no'} / "
                     f"{'yes' if r['message_warm'] else 'no'} |")
    return "\n".join(lines)


def cmd_cold_start(args: argparse.Namespace) -> int:
    from .common import CLIError

    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    bad = [c for c in cases if c not in CASES]
    if bad or not cases:
        raise CLIError(f"--cases takes a comma-separated list of {', '.join(CASES)}; got {args.cases!r}")
    if args.runs < 1:
        raise CLIError(f"--runs must be >= 1, got {args.runs}")
    root = Path(args.root) if args.root else Path(__file__).resolve().parents[2]
    print(f"lce-jump cold-start: {os.cpu_count()} cores, {_load()}, package from {root.name}/",
          file=sys.stderr)
    rows = measure(cases, args.runs, root)
    print(format_table(rows, args.runs))
    print(f"({os.cpu_count()} cores, {_load()} at the end)")
    return 0


def register(sub) -> None:
    """Add ``lce-jump warmup`` and ``lce-jump cold-start`` to the ``lce-jump`` parser."""
    sp = sub.add_parser("warmup", help="compile the kernels into numba's cache (once, after installing)")
    sp.set_defaults(func=cmd_warmup)
    sp = sub.add_parser("cold-start", help="measure the first run's compile, cold and warm cache")
    _add_cold_start_args(sp)
    sp.set_defaults(func=cmd_cold_start)


def _add_cold_start_args(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--cases", default=",".join(CASES),
                    help=f"comma-separated cases (default {','.join(CASES)})")
    sp.add_argument("--runs", type=int, default=3, help="runs of each case, cold and warm (default 3)")
    sp.add_argument("--root", help="import the package from this checkout (default: this one)")


if __name__ == "__main__":  # pragma: no cover
    parser = argparse.ArgumentParser(prog="python -m lce_jump_env.cli.cold_start",
                                     description=__doc__.split("\n\n")[0])
    _add_cold_start_args(parser)
    sys.exit(cmd_cold_start(parser.parse_args()))
