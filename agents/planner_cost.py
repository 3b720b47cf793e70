"""What the benchmark's planners cost, against their reference implementations, in one process.

    python -m agents.planner_cost [--planners mpc tree] [--envs 4] [--repeats 3]
        [--reference-decisions 6]

For each planner and case of the benchmark (``mpc`` on :data:`agents.lib.registry.MPC_CASES`,
``tree`` on ``height_cycle``), the planner as the benchmark builds it runs whole episodes (with
the benchmark's 240-beat extension on the cases judged by success) on ``--envs`` benchmark seeds
(20000 ..), batched as the benchmark runs them; the reference implementation (``mpc``: the full
search at every decision; ``tree``: every sequence simulated from the root at every decision)
runs the first ``--reference-decisions`` decisions of the same episodes, and its cost per
episode is that rate times the episode's decisions (its cost per decision does not depend on
the phase of the episode: every decision simulates the same number of sequences). Each row is
the median of ``--repeats`` runs, the reference and the new interleaved. Columns: wall seconds
per episode and their ratio, the same in CPU seconds of the process's threads (the cost the
wall time hides on a busy machine), the share of the new planner's wall time inside the kernel (every call
of ``BalloonBatch.run``, the env's own included) and the decisions simulated per decision taken.
The outcomes of the faster planners are tested in ``tests/test_planners_speed.py``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

from lce_jump_env.control.policies import PlannerPolicy
from lce_jump_env.plant import BalloonBatch

from .lib.episodes import hold_steps_for, run_episodes
from .lib.registry import EVAL_SEED, MPC_CASES, case_spec, env_of, mpc_planner, tree_planner

PLANNER_CASES = {"mpc": tuple(MPC_CASES), "tree": ("height_cycle",)}


class _KernelClock:
    """Adds the wall time of every ``BalloonBatch.run`` (a kernel call) while active."""

    def __init__(self) -> None:
        self.spent = 0.0
        self._run = BalloonBatch.run

    def __enter__(self) -> _KernelClock:
        clock, run = self, self._run

        def timed(batch: BalloonBatch) -> None:
            t0 = time.perf_counter()
            run(batch)
            clock.spent += time.perf_counter() - t0

        BalloonBatch.run = timed  # type: ignore[method-assign]
        return self

    def __exit__(self, *exc: Any) -> None:
        BalloonBatch.run = self._run  # type: ignore[method-assign]


def _episodes(factory: Callable[[int], Any], case: str, seeds: list[int], steps: int | None
              ) -> tuple[float, float, float, float]:
    """(wall s, CPU s of the process's threads, kernel s, simulated decisions per decision) of
    ``seeds`` episodes."""
    env_id, kw = env_of(case)
    made: list[Any] = []

    def build(n: int) -> Any:
        made.append(factory(n))
        return made[-1]

    hold = hold_steps_for(env_id, kw) if case_spec(case)["metric"] == "success" else 0
    pol = PlannerPolicy("planner", env_id, kw, build)
    with _KernelClock() as clock:
        t0, c0 = time.perf_counter(), time.process_time()
        run_episodes(pol, seeds, env_id=env_id, base_kwargs=kw, steps=steps,
                     hold_steps=0 if steps else hold)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return wall, cpu, clock.spent, _simulated(made[-1])


def _simulated(ctrl: Any) -> float:
    """Decisions the planner simulated per decision it took."""
    if hasattr(ctrl, "n_rollouts"):  # mpc: every planned env's candidates, each cfg.length long
        return ctrl.n_rollouts * ctrl.cfg.length / max(ctrl.n_planned, 1)
    return ctrl.n_simulated / max(ctrl.n_decided, 1)


def measure(planner: str, case: str, envs: int, repeats: int, ref_decisions: int
            ) -> dict[str, Any]:
    """One row of the table."""
    import gymnasium as gym

    env_id, kw = env_of(case)
    hold = hold_steps_for(env_id, kw) if case_spec(case)["metric"] == "success" else 0
    decisions = int(gym.spec(env_id).max_episode_steps) + hold
    if planner == "mpc":
        (new, setting), (ref, _) = mpc_planner(case), mpc_planner(case, reference=True)
    else:
        (new, setting), (ref, _) = tree_planner(), tree_planner(reference=True)
    seeds = list(range(EVAL_SEED, EVAL_SEED + envs))
    _episodes(new, case, seeds[:1], 2)  # compile and warm the caches
    ref_s, new_s, ref_c, new_c, kern, sim_ref, sim_new = [], [], [], [], [], 0.0, 0.0
    for _ in range(repeats):
        w, c, _, sim_ref = _episodes(ref, case, seeds, ref_decisions)
        ref_s.append(w / ref_decisions * decisions / envs)
        ref_c.append(c / ref_decisions * decisions / envs)
        w, c, k, sim_new = _episodes(new, case, seeds, None)
        new_s.append(w / envs)
        new_c.append(c / envs)
        kern.append(k / w)
    med = statistics.median
    r, n = med(ref_s), med(new_s)
    return {"planner": planner, "case": case, "setting": setting, "ref": r, "new": n,
            "ratio": r / n, "ref_cpu": med(ref_c), "new_cpu": med(new_c),
            "cpu_ratio": med(ref_c) / med(new_c), "kernel": med(kern), "sim_ref": sim_ref,
            "sim_new": sim_new, "decisions": decisions}


def table(rows: list[dict[str, Any]]) -> list[str]:
    out = ["| planner | case | wall s per episode: reference | new | ratio | CPU s per episode: "
           "reference | new | ratio | new: wall in the kernel | simulated decisions per "
           "decision: reference / new |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['planner']} | {r['case']} | {r['ref']:.2f} | {r['new']:.2f} | "
                   f"{r['ratio']:.1f}x | {r['ref_cpu']:.2f} | {r['new_cpu']:.2f} | "
                   f"{r['cpu_ratio']:.1f}x | {100 * r['kernel']:.0f} % | {r['sim_ref']:.0f} / "
                   f"{r['sim_new']:.0f} |")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.planner_cost",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--planners", nargs="+", default=list(PLANNER_CASES),
                    choices=list(PLANNER_CASES))
    ap.add_argument("--cases", nargs="+", default=None,
                    help="only these of the planners' cases (default: all of them)")
    ap.add_argument("--envs", type=int, default=4, help="episodes (seeds) per run, batched")
    ap.add_argument("--repeats", type=int, default=3, help="runs per row (the median)")
    ap.add_argument("--reference-decisions", type=int, default=6,
                    help="decisions of the reference per run (its rate times an episode)")
    args = ap.parse_args(argv)
    for name in ("envs", "repeats", "reference_decisions"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be at least 1")
    import lce_jump_env  # noqa: F401 - registers the env ids

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    rows = []
    for planner in args.planners:
        for case in PLANNER_CASES[planner]:
            if args.cases is None or case in args.cases:
                rows.append(measure(planner, case, args.envs, args.repeats,
                                    args.reference_decisions))
                print(f"{planner} on {case}: {rows[-1]['setting']}", flush=True)
    print(f"\n{os.cpu_count()} cores, load average before {load:.2f}; {args.envs} episodes per "
          f"run (seeds {EVAL_SEED} ..), median of {args.repeats} runs; the reference from "
          f"{args.reference_decisions} decisions per run\n")
    print("\n".join(table(rows)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
