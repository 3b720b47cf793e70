"""The cost and the speed-up of running sweeps on Ray, printed as the tables of docs/scaling.md.

    python -m lce_jump_env.cli.bench_ray [--repeats 3] [--showcase-starts 16] [--no-showcase]

It starts its own Ray cluster on this machine (``ray.cluster_utils.Cluster``: a head node, then a
second node, one CPU each) and measures, for a sweep of cheap runs and one of expensive runs:

* the local path in this process with one numba thread (the CPU of one node) and with every
  thread, the baselines;
* the same rows as Ray tasks on one node and on two nodes;

each the median of ``--repeats`` runs after a warm-up run (which starts the workers and loads
the compiled kernels), with every ratio against the local one-thread baseline measured in the
same process, and a check that every result equals the local one bit for bit. The per-task
overhead is ``(Ray on one node - local on one thread) / tasks``, and the round trip of empty
tasks. Tasks that sleep (holding a CPU slot, using no CPU, so the load of the machine does not
matter) show how Ray's placement strategies share work between the two nodes. The showcase runs the paper's 24 example points with ``--showcase-starts`` starts each
to ``t = 20000`` (converged periodic runs stop early) on both nodes, and projects the full size
(256 starts) to N machines.

Network: Ray binds to the machine's interface address; to keep every Ray process on loopback,
run this inside a network namespace with only ``lo``, e.g. ``unshare -n sh -c 'ip link set lo
up; python -m lce_jump_env.cli.bench_ray'`` (the command prints every node's address).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from typing import Any, Callable

import numpy as np

from ..analysis import sweeps as sw
from ..analysis.cache import _encode
from ..distributed import LocalExecutor, RayExecutor, require_ray
from ..report.paper import PAPER_EXAMPLES
from ..params import BalloonParams


def _noop(x: int) -> int:
    return x


def _sleep(i: int, uneven: bool) -> str:
    """A task that holds its CPU slot without using the CPU (robust to the machine's load):
    0.3 s, or 0.6 s and 0.05 s alternately; returns its node."""
    import ray

    time.sleep((0.6 if i % 2 == 0 else 0.05) if uneven else 0.3)
    return ray.get_runtime_context().get_node_id()


def _placement(lines: list[str], repeats: int) -> None:
    """How Ray's placement strategies share 16 tasks between the two one-CPU nodes."""
    rows = []
    for uneven, ideal in ((False, 16 * 0.3 / 2), (True, 8 * 0.65 / 2)):
        for strat in ("SPREAD", "DEFAULT"):
            ex = RayExecutor(scheduling_strategy=strat)
            got: list[list[str]] = []

            def go():
                out = [n for _, n in ex.imap(_sleep, ((i, uneven) for i in range(16)))]
                got.append(out)

            t, _ = _median(go, repeats)
            counts = sorted((got[-1].count(n) for n in set(got[-1])), reverse=True)
            rows.append(["0.6 s / 0.05 s alternately" if uneven else "0.3 s each", strat,
                         f"{t:.2f}", f"{ideal:.2f}", " + ".join(map(str, counts))])
    lines += _table(["16 tasks", "strategy", "wall (s)", "ideal on 2 nodes (s)",
                     "tasks per node (last run)"], rows)


def _rows(kind: str) -> tuple[np.ndarray, np.ndarray, sw.SweepSettings, str]:
    """``(P, S, settings, description)`` of the cheap or the expensive sweep."""
    if kind == "cheap":
        vals = np.linspace(0.45, 0.55, 512)
        st = sw.SweepSettings(t_end=100.0, transient=50.0, keep=20)
        what = "512 runs of t = 100 (I = 0.45..0.55)"
    else:
        vals = np.linspace(0.45, 0.55, 48)
        st = sw.SweepSettings(t_end=20000.0, transient=15000.0, keep=20)
        what = ("48 runs of t = 20000 (I = 0.45..0.55: periodic runs stop early, chaotic ones "
                "run on: uneven)")
    b = BalloonParams()
    P = np.array([b.replace(I=float(v)).as_array() for v in vals])
    S = sw.perturbed_starts(P.shape[0], eps=0.0)
    return P, S, st, what


def _same(a: list, b: list) -> bool:
    ea, eb = _encode(a), _encode(b)
    return all(np.array_equal(ea[k], eb[k], equal_nan=ea[k].dtype.kind == "f") for k in ea)


def _median(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    out = fn()  # warm-up: workers started, kernels loaded
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def _local(P, S, st, threads: int) -> list:
    import numba

    old = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        return sw.run_many(P, S, st, block=64, executor=LocalExecutor())
    finally:
        numba.set_num_threads(old)


def _table(head: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    return out + ["| " + " | ".join(r) + " |" for r in rows]


def run(repeats: int = 3, showcase_starts: int = 16, showcase: bool = True) -> list[str]:
    ray = require_ray()
    from ray.cluster_utils import Cluster

    lines: list[str] = []
    load0 = os.getloadavg()[0]
    cluster = Cluster(initialize_head=True, head_node_args=dict(num_cpus=1,
                                                                include_dashboard=False))
    try:
        ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
        res: dict[str, dict[str, Any]] = {}
        for kind in ("cheap", "expensive"):
            P, S, st, what = _rows(kind)
            t1, ref = _median(lambda: _local(P, S, st, 1), repeats)
            t2, r2 = _median(lambda: _local(P, S, st, 2), repeats)
            res[kind] = dict(what=what, n=P.shape[0], local1=t1, local2=t2, ref=ref,
                             same=[_same(ref, r2)])
        ex = RayExecutor()
        t_noop, _ = _median(lambda: list(ex.imap(_noop, ((i,) for i in range(200)))), repeats)
        for kind, r in res.items():
            P, S, st, _ = _rows(kind)
            r["tasks"] = math.ceil(r["n"] / ex.chunk_rows(r["n"], 64))
            r["ray1"], out = _median(lambda: sw.run_many(P, S, st, executor=ex), repeats)
            r["same"].append(_same(r["ref"], out))
        # the overhead itself: the cheap rows in many small tasks (8 rows each) on one node
        P, S, st, _ = _rows("cheap")
        fine = RayExecutor(chunks_per_cpu=64)
        n_fine = math.ceil(P.shape[0] / fine.chunk_rows(P.shape[0], 64))
        fine_rows = fine.chunk_rows(P.shape[0], 64)
        t_fine, out = _median(lambda: sw.run_many(P, S, st, executor=fine), repeats)
        res["cheap"]["same"].append(_same(res["cheap"]["ref"], out))
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        nodes = [n for n in ray.nodes() if n["Alive"]]
        ex2 = RayExecutor()
        for kind, r in res.items():
            P, S, st, _ = _rows(kind)
            r["tasks2"] = math.ceil(r["n"] / ex2.chunk_rows(r["n"], 64))
            r["ray2"], out = _median(lambda: sw.run_many(P, S, st, executor=ex2), repeats)
            r["same"].append(_same(r["ref"], out))
        lines.append(f"nodes: {len(nodes)}, addresses "
                     f"{sorted({n['NodeManagerAddress'] for n in nodes})}, one CPU each; "
                     f"{os.cpu_count()} cores on the machine, load average {load0:.2f} at the "
                     f"start, {os.getloadavg()[0]:.2f} now; median of {repeats} after a warm-up")
        lines.append("")
        rows = []
        for kind, r in res.items():
            rows.append([kind, r["what"], f"{r['local1']:.3f}", f"{r['local2']:.3f} "
                         f"({r['local1'] / r['local2']:.2f}x)",
                         f"{r['ray1']:.3f} ({r['local1'] / r['ray1']:.2f}x, {r['tasks']} tasks)",
                         f"{r['ray2']:.3f} ({r['local1'] / r['ray2']:.2f}x, {r['tasks2']} tasks)",
                         f"{r['ray1'] / r['ray2']:.2f}x",
                         "yes" if all(r["same"]) else "NO"])
        lines += _table(["sweep", "rows", "local, 1 thread (s)", "local, 2 threads (s)",
                         "Ray, 1 node (s)", "Ray, 2 nodes (s)", "2 nodes / 1 node",
                         "bit for bit"], rows)
        c = res["cheap"]
        lines.append("")
        lines.append(f"per-task overhead on one node: the cheap sweep in {c['tasks']} tasks "
                     f"({c['ray1']:.3f} - {c['local1']:.3f}) s / {c['tasks']} = "
                     f"{1e3 * (c['ray1'] - c['local1']) / c['tasks']:.1f} ms; in {n_fine} tasks "
                     f"of {fine_rows} rows {t_fine:.3f} s: ({t_fine:.3f} - "
                     f"{c['local1']:.3f}) s / {n_fine} = "
                     f"{1e3 * (t_fine - c['local1']) / n_fine:.1f} ms; empty tasks: "
                     f"{1e3 * t_noop / 200:.2f} ms each (200 round trips, {ex.window} in flight)")
        lines.append("")
        _placement(lines, repeats)
        if showcase:
            lines.append("")
            lines += _showcase(ex2, showcase_starts, nodes=len(nodes))
            lines.append("")
            lines += _regime_showcase(ex2, nodes=len(nodes))
    finally:
        ray.shutdown()
        cluster.shutdown()
    return lines


def _showcase(ex, starts: int, nodes: int) -> list[str]:
    """The 24 example points x ``starts`` starts to t = 20000 on the cluster."""
    b = BalloonParams()
    points = [(param, v) for _, param, vp, vc, _ in PAPER_EXAMPLES for v in (vp, vc)]
    st = sw.SweepSettings(t_end=20000.0, transient=15000.0, keep=50)
    P = np.repeat(np.array([b.replace(**{p: v}).as_array() for p, v in points]), starts, axis=0)
    S = np.tile(sw.perturbed_starts(starts, eps=1e-9), (len(points), 1))
    t0 = time.perf_counter()
    c0 = time.process_time()
    runs = sw.run_many(P, S, st, executor=ex)
    wall = time.perf_counter() - t0
    kinds = [r.regime.kind for r in runs]
    frac = {k: kinds.count(k) / len(kinds) for k in sorted(set(kinds))}
    full = 256 / starts
    cpu_s = wall * nodes  # both nodes busy for the whole run (one CPU each)
    out = [f"showcase: the paper's {len(points)} example points x {starts} starts to t = 20000 "
           f"(transient 15000; converged periodic runs stop early) = {P.shape[0]} runs on "
           f"{nodes} nodes: {wall:.1f} s wall ({cpu_s:.0f} node-CPU s, driver CPU "
           f"{time.process_time() - c0:.1f} s); regimes "
           + ", ".join(f"{k} {v:.0%}" for k, v in frac.items())]
    rows = []
    for n in (1, 2, 8, 32, 128):
        # linear in the runs; N one-CPU nodes at the two-node efficiency measured here
        t = cpu_s * full / n
        rows.append([str(n), f"{t / 60:.1f} min" if t < 3600 else f"{t / 3600:.1f} h"])
    out.append("")
    out += _table([f"one-CPU nodes (256 starts = {full:g} x this run)", "projected wall time"],
                  rows)
    return out


def _regime_showcase(ex, nodes: int, cells: int = 8, starts: int = 8) -> list[str]:
    """The I x C0 regime map (I 0.45 .. 0.55, C0 0.35 .. 0.45, the settings of
    :func:`~lce_jump_env.analysis.sweeps.regime_map`) on a ``cells x cells`` grid with ``starts``
    perturbed starts per cell, as one batch of runs on the cluster; cells whose starts end in
    different regimes are multistable."""
    b = BalloonParams()
    I, C0 = np.linspace(0.45, 0.55, cells), np.linspace(0.35, 0.45, cells)
    st = sw.SweepSettings(t_end=4000.0, transient=2500.0, keep=20)
    grid = [b.replace(I=float(i), C0=float(c)).as_array() for c in C0 for i in I]
    P = np.repeat(np.array(grid), starts, axis=0)
    S = np.tile(sw.perturbed_starts(starts, eps=1e-9), (len(grid), 1))
    t0 = time.perf_counter()
    runs = sw.run_many(P, S, st, executor=ex)
    wall = time.perf_counter() - t0
    labels = np.array([r.regime.label for r in runs]).reshape(len(grid), starts)
    multi = float(np.mean([len(set(row)) > 1 for row in labels]))
    full = 41 * 41 / len(grid)
    cpu_s = wall * nodes
    out = [f"regime map: I x C0 on {cells} x {cells} cells x {starts} starts per cell (t = 4000, "
           f"transient 2500) = {P.shape[0]} runs on {nodes} nodes: {wall:.1f} s wall; "
           f"{multi:.0%} of the cells multistable (their starts end in regimes of different labels: "
           f"kind, period, jumps)"]
    rows = []
    for n in (1, 2, 8, 32, 128):
        t = cpu_s * full / n
        rows.append([str(n), f"{t / 60:.1f} min" if t < 3600 else f"{t / 3600:.1f} h"])
    out.append("")
    out += _table([f"one-CPU nodes (the 41 x 41 grid, 8 starts = {full:.1f} x this run)",
                   "projected wall time"], rows)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m lce_jump_env.cli.bench_ray",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--showcase-starts", type=int, default=16)
    ap.add_argument("--no-showcase", action="store_true")
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.showcase_starts < 1:
        ap.error("--repeats and --showcase-starts must be >= 1")
    print("\n".join(run(args.repeats, args.showcase_starts, not args.no_showcase)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
