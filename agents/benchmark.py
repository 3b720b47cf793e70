"""Benchmark of chaos-control policies: paired tests on many seeds, robustness, two leagues.

    python -m agents.benchmark [--tasks ...] [--seeds 200] [--planner-seeds 20]
        [--conditions nominal noise_1e-4 noise_1e-3 no_phi mismatch] [--controllers ...]
        [--models lce_jump_env/models] [--out docs] [--cache docs/benchmark_cells.json.gz]
        [--fresh] [--report]

Every controller runs one episode on each evaluation seed (``EVAL_SEED ..``; the sampling
planner ``mpc`` on the first ``--planner-seeds`` of them), through :mod:`agents.lib.episodes`: all
seeds of a cell at once on the vector env, with outcomes that equal one ``gymnasium.make`` env
per seed, seed by seed. Each episode goes on for 240 beats past its time limit, to ask whether
the orbit holds. The same seeds run under each robustness condition (an env option):
observation noise of 1e-4 and 1e-3 observation scales, the cis fraction ``phi`` not observed,
and a plant whose parameters lie within +-2 % of the nominal model that controllers know.

Two leagues, side by side: **policies** act from the observation (the classical controllers,
SB3 PPO/SAC, any model folder ``<models>/<name>_<task>``), **planners** read or simulate the
simulator (``fvi``, ``mpc``: upper bounds). A controller beats the best constant only where a
paired test over the same seeds says so at 95 %: McNemar on success, a paired bootstrap of the
mean otherwise (apex height on the height tasks, the return on ``chaotic``).

Tuning (the constant sweep, the feedback gain, the OGY fit) uses other seeds (``TUNE_SEED ..``).
Finished cells are kept in ``--cache``, by default the committed
``docs/benchmark_cells.json.gz`` (:mod:`agents.lib.cells`: every cell's per-seed outcomes),
keyed by the controller's files and the conditions, so that a retrained model is re-evaluated
and nothing else is; an interrupted run resumes where it stopped, a corrupt cache is set aside
with a warning. ``--report`` computes nothing: it rebuilds the report from the cells there are
(seconds, from a fresh clone), leaving out the cells not computed. Writes ``<out>/benchmark.md``, ``<out>/benchmark.csv`` (one row per cell and
condition) and ``<out>/figures/benchmark_*.png``.

The tasks, conditions and controllers (what each controller name builds) are
:mod:`agents.lib.registry`; the statistics and the report :mod:`agents.lib.report`; here the
cells, their cache and the command.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from lce_jump_env.control.policies import Policy, load_policy
from lce_jump_env.distributed import DistributedError, maybe_ray, ray_address

from .lib.cells import CELLS_FILE, read_cells, write_cells
from .lib.episodes import hold_steps_for, run_episodes
from .lib.registry import (
    CACHE_VERSION,
    CANNOT_LOAD,
    CONDITIONS,
    CONTROLLERS,
    DEFAULT_TASKS,
    EVAL_SEED,
    MODELS_OF,
    PLANNER_ROBUSTNESS,
    PLANNERS,
    TASKS,
    ConstantPolicy,
    controller_for,
    env_of,
    model_folders,
    task_spec,
    tune,
)
from .lib.report import compare, goals, training_lines, write_outputs

# ----------------------------------------------------------------------------------------------
# cells
# ----------------------------------------------------------------------------------------------
OUTCOME_KEYS = ("seed", "episode_return", "success", "on_target", "holds", "apex_mean",
                "n_apexes", "control_effort", "stabilised_at", "sim_failed", "actions_hash")


def _valid_cell(cell: Any, seeds: list[int]) -> bool:
    try:
        eps = cell["episodes"]
        return (isinstance(cell["setting"], str) and [e["seed"] for e in eps] == seeds
                and all(set(OUTCOME_KEYS) <= set(e) for e in eps))
    except (KeyError, TypeError):
        return False


def load_cache(path: Path, fresh: bool) -> dict[str, Any]:
    """The cache at ``path``: ``{}`` when fresh, missing, or unreadable (set aside)."""
    if fresh or not path.is_file():
        return {}
    try:
        cache = read_cells(path)
        if not isinstance(cache, dict) or cache.get("version") != CACHE_VERSION:
            raise ValueError(f"version {cache.get('version') if isinstance(cache, dict) else '?'}"
                             f", expected {CACHE_VERSION}")
        return cache
    except (ValueError, OSError) as e:
        bad = path.with_name(path.name + ".corrupt")
        os.replace(path, bad)
        print(f"benchmark: the cache {path} is unusable ({e}); moved it to {bad} and starting "
              f"afresh", file=sys.stderr)
        return {}


def _none_nan(v: Any) -> Any:
    return None if isinstance(v, float) and not math.isfinite(v) else v


def run_cell(pol: Policy, task: str, cond: str, seeds: list[int]) -> dict[str, Any]:
    env_id, kw = env_of(task)
    spec = task_spec(task)
    hold = hold_steps_for(env_id, kw) if spec["metric"] == "success" else 0
    t0 = time.perf_counter()
    # the task's own env (a policy trained with shaping terms is judged on the task's reward)
    outs = run_episodes(pol, seeds, env_id=env_id, base_kwargs={**kw, **CONDITIONS[cond]},
                        hold_steps=hold)
    wall = time.perf_counter() - t0
    return {"episodes": [{k: _none_nan(v) for k, v in o.as_dict().items()} for o in outs],
            "wall_s": wall, "hold_steps": hold}


def remote_cell(name: str, task: str, tuned: dict[str, Any], models: str, cond: str,
                seeds: list[int]) -> dict[str, Any]:
    """:func:`run_cell` of controller ``name`` on a Ray worker: the policy rebuilt there (its
    model folder read from ``models``, a path every worker sees) and its outcomes the same as
    here, episode by episode."""
    import lce_jump_env  # noqa: F401 - registers the env ids on the worker

    pol, setting, _ = controller_for(name, task, tuned, Path(models))
    if pol is None:
        raise RuntimeError(f"{name} on {task}: {setting} (on the worker)")
    return run_cell(pol, task, cond, seeds)


def scaling(models: Path, seeds_list: tuple[int, ...] = (25, 50, 100, 200), repeats: int = 3
            ) -> list[str]:
    """Wall time of one cell against its number of seeds (median of ``repeats``), for the
    uncontrolled balloon and the shipped PPO policy of ``period2_cycle`` (with the 240-beat
    extension): the table ``--scaling`` prints."""
    env_id, kw = env_of("period2_cycle")
    pols = [ConstantPolicy("uncontrolled", env_id, kw, [0.0], "")]
    d = models / "ppo_period2_cycle"
    if d.is_dir():
        pols.append(load_policy(d))
    hold = hold_steps_for(env_id, kw)
    run_episodes(pols[0], [0, 1], env_id=env_id, base_kwargs=kw, steps=5)  # compile, warm caches
    rows = ["| controller | " + " | ".join(f"{n} seeds" for n in seeds_list) + " | s per episode at "
            f"{seeds_list[-1]} |", "|---|" + "---|" * (len(seeds_list) + 1)]
    for pol in pols:
        ts = []
        for n in seeds_list:
            rep = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                run_episodes(pol, range(EVAL_SEED, EVAL_SEED + n), env_id=env_id, base_kwargs=kw,
                             hold_steps=hold)
                rep.append(time.perf_counter() - t0)
            ts.append(float(np.median(rep)))
        rows.append(f"| {pol.name} | " + " | ".join(f"{t:.2f} s" for t in ts)
                    + f" | {ts[-1] / seeds_list[-1]:.4f} |")
    return rows


# ----------------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.benchmark", description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", nargs="+", default=list(DEFAULT_TASKS), choices=list(TASKS))
    ap.add_argument("--controllers", nargs="+", default=None,
                    help=f"controller names (default: {', '.join(CONTROLLERS)} and every trained "
                         f"model folder <models>/<name>_<task>)")
    ap.add_argument("--seeds", type=int, default=200, help="evaluation seeds per cell")
    ap.add_argument("--planner-seeds", type=int, default=10,
                    help="seeds for the sampling planner mpc (the first of the same list)")
    ap.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    ap.add_argument("--models", default="lce_jump_env/models")
    ap.add_argument("--out", default="docs")
    ap.add_argument("--cache", default=CELLS_FILE,
                    help="the cells file (.json or .json.gz; default: the committed one)")
    ap.add_argument("--fresh", action="store_true", help="ignore the cache")
    ap.add_argument("--report", action="store_true",
                    help="compute nothing: rebuild the report from the cells in --cache")
    ap.add_argument("--ray", metavar="ADDRESS", default=None,
                    help="run the cells as Ray tasks on the cluster at ADDRESS ('local': a Ray "
                         "started for this run; default $LCE_RAY_ADDRESS, else here); the same "
                         "outcomes, episode by episode (needs pip install -e '.[ray]')")
    ap.add_argument("--scaling", action="store_true",
                    help="only print how a cell's wall time grows with its seeds, and exit")
    ap.add_argument("--training", action="store_true",
                    help="only print the training time of every model folder in --models, "
                         "against the 60-minute budget of a policy, and exit")
    args = ap.parse_args(argv)
    if args.training:
        if not Path(args.models).is_dir():
            ap.error(f"--models {args.models}: no such folder of trained models")
        print("\n".join(training_lines(Path(args.models))))
        return 0
    if args.scaling:
        import lce_jump_env  # noqa: F401 - registers the env ids

        print("\n".join(scaling(Path(args.models))))
        return 0
    if args.seeds < 1 or args.planner_seeds < 1:
        ap.error("--seeds and --planner-seeds must be at least 1")
    if "nominal" not in args.conditions:
        args.conditions = ["nominal"] + args.conditions
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".benchmark_write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        ap.error(f"--out {out}: cannot write there ({e})")
    from tqdm import tqdm

    import lce_jump_env  # noqa: F401 - registers the env ids

    models = Path(args.models)
    cache_p = Path(args.cache)
    cache_p.parent.mkdir(parents=True, exist_ok=True)
    cache = load_cache(cache_p, args.fresh)
    cache["version"] = CACHE_VERSION

    def save() -> None:
        if not args.report:
            write_cells(cache_p, cache)

    seeds = list(range(EVAL_SEED, EVAL_SEED + args.seeds))
    pseeds = seeds[:args.planner_seeds]
    t_start = time.perf_counter()
    res: dict[str, Any] = {"tasks": {}}
    bar = tqdm(desc="benchmark cells", unit="cell")
    try:
        with maybe_ray(ray_address(args.ray)) as ex:
            if ex.name != "local":
                print(f"benchmark: on Ray ({ray_address(args.ray)}): {ex.cpus} CPU(s), one task "
                      f"per cell", file=sys.stderr)
            jobs: list[tuple] = []  # key, its cells, condition, setting, label, arguments
            for task in args.tasks:
                if args.report and f"tune{CACHE_VERSION}/{task}" not in cache:
                    continue  # never computed: not in the report
                tuned = tune(task, cache, save)
                names = list(args.controllers or CONTROLLERS)
                if args.controllers is None:
                    found = {**model_folders(models, MODELS_OF.get(task, task)),
                             **model_folders(models, task)}
                    names += [n for n in found if n not in names]
                tr = {"tuned": tuned, "controllers": {}}
                res["tasks"][task] = tr
                for name in names:
                    pol, setting, fp = controller_for(name, task, tuned, models)
                    league = "planner" if (pol is not None and pol.needs_simulator) \
                        or name in PLANNERS else "policy"
                    cr = {"setting": setting, "league": league, "cells": {}}
                    tr["controllers"][name] = cr
                    if pol is None:
                        if setting.startswith(CANNOT_LOAD):
                            print(f"benchmark: {name} on {task} skipped: {setting}",
                                  file=sys.stderr)
                        continue
                    sd = pseeds if name == "mpc" else seeds
                    for cond in args.conditions:
                        if league == "planner" and cond != "nominal" \
                                and task not in PLANNER_ROBUSTNESS:
                            continue  # the planners' robustness (their CPU cost): period 1 only
                        key = f"v{CACHE_VERSION}/{task}/{name}/{cond}/{fp}"
                        if task_spec(task)["metric"] == "success":
                            # success needs a beating balloon: once a guard of the recorder
                            # (a lit coating within 20 decisions), now the env's is_success (a
                            # light switch within max_cycle_time); equal on these seeds (notes)
                            key += "/beating"
                        cell = cache.get(key)
                        if cell is not None and not _valid_cell(cell, sd):
                            print(f"benchmark: cached cell {key} does not match these seeds or "
                                  f"is malformed; recomputing", file=sys.stderr)
                            cell = None
                        if cell is None and args.report:
                            continue  # not computed: left out of the report
                        cr["cells"][cond] = cell
                        if cell is None:
                            # here the policy itself; on Ray what rebuilds it on the worker
                            job = (pol, task, cond, sd) if ex.name == "local" else \
                                (name, task, tuned, str(models.resolve()), cond, sd)
                            jobs.append((key, cr["cells"], cond, setting,
                                         f"{task}/{name}/{cond}", job))
                        else:
                            bar.update()
            # the cells not cached: in order here, as Ray tasks (any order) on a cluster
            fn = run_cell if ex.name == "local" else remote_cell
            for k, cell in ex.imap(fn, (j[-1] for j in jobs)):
                key, cells, cond, setting, label, _ = jobs[k]
                cell["setting"] = setting
                cache[key] = cell
                cells[cond] = cell
                save()
                bar.set_description(label)
                bar.update()
        for task, tr in res["tasks"].items():
            # paired comparisons against the best constant (its cells cover every seed)
            base = tr["controllers"].get("best_constant", {}).get("cells", {})
            metric = task_spec(task)["metric"]
            for name, cr in tr["controllers"].items():
                if name == "best_constant":
                    continue
                cr["vs_best_constant"] = {c: compare(cell, base[c], metric)
                                          for c, cell in cr["cells"].items() if c in base}
    except DistributedError as e:
        bar.close()
        print(f"benchmark: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        save()
        print("\nbenchmark: interrupted; finished cells are in the cache, rerun to resume",
              file=sys.stderr)
        return 130
    bar.close()
    wall = time.perf_counter() - t_start
    cmd = "python -m agents.benchmark" + ("" if argv is None and len(sys.argv) <= 1 else " " + " ".join(
        sys.argv[1:] if argv is None else argv))
    write_outputs(res, out, cmd, args.seeds, args.planner_seeds, args.conditions, wall, models)
    print(f"benchmark: wrote {out / 'benchmark.md'} and {out / 'benchmark.csv'} "
          f"({wall:.0f} s)")
    for line in goals(res)[2:-1]:
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
