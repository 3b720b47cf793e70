"""What a round of fitted value iteration costs, phase by phase, the code before issue 28 against
today's, in one process.

    python -m agents.train_cost [--states 2048] [--sweeps 2] [--hidden 256] [--repeats 3]
        [--episodes 4]

The phases of a round of :mod:`agents.fvi` (``configs/fvi_period1_apex.yaml``'s settings, on a
reduced data set: ``--states`` section states near the apex orbit, seed 7):

- ``successors``: the 21 candidates' one-beat successors of every state
  (:class:`~lce_jump_env.control.lookahead.OneBeat`, numba; the same code before and now);
- ``fit``: ``--sweeps`` sweeps of the fit (the successors' values, the targets, ``epochs``
  passes of Adam), before (:func:`agents.lib.valuefit.reference_fit`, at the two torch threads
  ``agents.fvi`` used, and at one) and now (:func:`agents.lib.valuefit.fit_value` at its
  default one thread); the weights after each are checked equal bit for bit (``same``);
- ``evaluation``: ``--episodes`` episodes of the fitted controller from the chaos, batched (the
  round's evaluation and, at ``n_policy_envs`` envs, its data collection; the same code).

Each row is the median of ``--repeats`` runs, before and now interleaved. Columns: wall seconds
before, now and their ratio, the same in CPU seconds of the process's threads (the cost the
wall time hides on a shared machine), and the load average before the run. A full round costs
about ``successors`` times the new states over ``--states`` plus ``fit`` times the sweeps and
states over these plus the evaluation and the collection. The outcomes are tested in
``tests/test_train_speed.py``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

APEX_ENV = "LCEBalloonJumpCycle-v0"
APEX = {"decision": "apex"}


def _clock(fn: Callable[[], Any]) -> tuple[float, float, Any]:
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - w, time.process_time() - c, out


def _data(states: int) -> tuple[dict[str, Any], dict[str, np.ndarray], Any]:
    """The orbit model, a snapshot of ``states`` section states near the apex orbit and the
    one-beat model of the 21 candidates."""
    import gymnasium as gym

    import lce_jump_env  # noqa: F401 - registers the env ids
    from lce_jump_env.control import lookahead
    from lce_jump_env.control.section import DEVIATION_WEIGHTS, full_states

    model = {**lookahead.lqr_cost(APEX_ENV, APEX), "gamma": 0.95, "n_candidates": 21,
             "env_id": APEX_ENV, "env_kwargs": APEX}
    venv = gym.make_vec(APEX_ENV, num_envs=states, vectorization_mode="vector_entry_point",
                        **APEX)
    core = lookahead.plant_for_fvi(venv)
    cols = lookahead.check_section_env(core, APEX_ENV)
    rng = np.random.default_rng([7, 3])
    sc = rng.choice([1e-3, 3e-3, 1e-2, 3e-2, 1e-1], states)[:, None] * DEVIATION_WEIGHTS[cols]
    X = np.asarray(model["x_star"]) + sc * rng.standard_normal((states, 4))
    venv.reset(seed=7, options={"state": full_states(X, core.config.decision), "warmup": 0.0})
    snap = core.snapshot()
    config = core.config
    venv.close()
    model["scale"] = snap["S"][:, cols].std(axis=0).tolist()
    beat = lookahead.OneBeat(config, np.linspace(-1, 1, 21).astype(np.float32))
    return model, snap, beat


def _fit_once(fit: Callable[..., float], threads: int, model: dict[str, Any], X: np.ndarray,
              Xn: np.ndarray, ok: np.ndarray, cfg: Any, sweeps: int) -> tuple[float, float, Any]:
    import torch

    from lce_jump_env.control.lookahead import OrbitReward, value_net

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        torch.manual_seed(0)
        net = value_net(cfg.hidden)
        gen = torch.Generator().manual_seed(0)
        w, c, _ = _clock(lambda: fit(net, OrbitReward(model), X, Xn, ok, cfg, sweeps, gen))
    finally:
        torch.set_num_threads(before)
    return w, c, net


def measure(states: int, sweeps: int, hidden: int, repeats: int,
            episodes: int) -> list[dict[str, Any]]:
    """The rows of the table (see the module docstring)."""
    import torch

    from lce_jump_env.control.controllers import rollout
    from lce_jump_env.control.lookahead import FVIController

    from .lib.valuefit import fit_value, reference_fit

    class _Cfg:  # the fit's settings of configs/fvi_period1_apex.yaml
        gamma, epochs, batch_size, lr = 0.95, 6, 2048, 1e-3

    cfg = _Cfg()
    cfg.hidden = hidden
    model, snap, beat = _data(states)
    X = snap["S"][:, beat.cols].copy()
    rows: dict[str, dict[str, list[float]]] = {}

    def add(name: str, key: str, w: float, c: float) -> None:
        r = rows.setdefault(name, {})
        r.setdefault(key + "_w", []).append(w)
        r.setdefault(key + "_c", []).append(c)

    Xn, ok = beat(snap)
    for fit, threads in ((reference_fit, 2), (fit_value, 1)):  # torch's first calls (imports)
        _fit_once(fit, threads, model, X[:64], Xn[:64], ok[:64], cfg, 1)
    same = True
    net = None
    for _ in range(repeats):
        w, c, (Xn, ok) = _clock(lambda: beat(snap))
        add("successors", "new", w, c)
        w, c, ref = _fit_once(reference_fit, 2, model, X, Xn, ok, cfg, sweeps)
        add("fit, before at 2 threads", "ref", w, c)
        w, c, ref1 = _fit_once(reference_fit, 1, model, X, Xn, ok, cfg, sweeps)
        add("fit, before at 1 thread", "ref", w, c)
        w, c, net = _fit_once(fit_value, 1, model, X, Xn, ok, cfg, sweeps)
        add("fit, before at 2 threads", "new", w, c)
        add("fit, before at 1 thread", "new", w, c)
        same &= all(torch.equal(a, b) and torch.equal(a, b1) for a, b, b1 in
                    zip(net.parameters(), ref.parameters(), ref1.parameters()))
    model["hidden"] = hidden
    ctrl = FVIController(net, model)
    rollout(APEX_ENV, ctrl, 20_000, 1, env_kwargs=APEX)  # compile
    for _ in range(repeats):
        w, c, _ = _clock(lambda: rollout(APEX_ENV, FVIController(net, model), 20_000, episodes,
                                         env_kwargs=APEX))
        add("evaluation", "new", w, c)
    med = statistics.median
    out = []
    for name, r in rows.items():
        row = {"phase": name, "new": med(r["new_w"]), "new_cpu": med(r["new_c"])}
        if "ref_w" in r:
            row.update(ref=med(r["ref_w"]), ref_cpu=med(r["ref_c"]), same=same)
        out.append(row)
    return out


def table(rows: list[dict[str, Any]]) -> list[str]:
    out = [("| phase | wall s: before | now | ratio | CPU s: before | now | ratio | "
            "same weights |"), "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "ref" in r:
            out.append(f"| {r['phase']} | {r['ref']:.2f} | {r['new']:.2f} | "
                       f"{r['ref'] / r['new']:.1f}x | {r['ref_cpu']:.2f} | {r['new_cpu']:.2f} | "
                       f"{r['ref_cpu'] / r['new_cpu']:.1f}x | {'yes' if r['same'] else 'NO'} |")
        else:
            out.append(f"| {r['phase']} | (same code) | {r['new']:.2f} | | (same code) | "
                       f"{r['new_cpu']:.2f} | | |")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.train_cost",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--states", type=int, default=2048, help="section states of the data")
    ap.add_argument("--sweeps", type=int, default=2, help="sweeps of each fit")
    ap.add_argument("--hidden", type=int, default=256, help="width of the value net")
    ap.add_argument("--repeats", type=int, default=3, help="runs per row (the median)")
    ap.add_argument("--episodes", type=int, default=4, help="episodes of the evaluation")
    args = ap.parse_args(argv)
    for name in ("states", "sweeps", "hidden", "repeats", "episodes"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} must be at least 1, got {getattr(args, name)}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    rows = measure(args.states, args.sweeps, args.hidden, args.repeats, args.episodes)
    print(f"\n{os.cpu_count()} cores, load average before {load:.2f}; {args.states} states near "
          f"the apex orbit, 21 candidates, {args.sweeps} sweeps of 6 epochs at {args.hidden} "
          f"hidden units, {args.episodes} evaluation episodes (seeds 20000 ..); median of "
          f"{args.repeats} runs; now: the fit at 1 torch thread\n")
    print("\n".join(table(rows)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
