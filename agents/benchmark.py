"""Benchmark of chaos-control policies: paired tests on many seeds, robustness, two leagues.

    python -m agents.benchmark [--cases ...] [--seeds 200] [--planner-seeds 20]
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
SB3 PPO/SAC, any model folder ``<models>/<name>_<case>``), **planners** read or simulate the
simulator (``fvi``, ``mpc``: upper bounds). A controller beats the best constant only where a
paired test over the same seeds says so at 95 %: McNemar on success, a paired bootstrap of the
mean otherwise (apex height on the height cases, the return on ``chaotic``).

Tuning (the constant sweep, the feedback gain, the OGY fit) uses other seeds (``TUNE_SEED ..``).
Finished cells are kept in ``--cache``, by default the committed
``docs/benchmark_cells.json.gz`` (:mod:`agents.lib.cells`: every cell's per-seed outcomes),
keyed by the controller's files and the conditions, so that a retrained model is re-evaluated
and nothing else is; an interrupted run resumes where it stopped, a corrupt cache is set aside
with a warning. ``--report`` computes nothing: it rebuilds the report from the cells there are
(seconds, from a fresh clone), leaving out the cells not computed. Writes ``<out>/benchmark.md``, ``<out>/benchmark.csv`` (one row per cell and
condition) and ``<out>/figures/benchmark_*.png``.

The cases (an env id and its kwargs: what a cell runs on), conditions and controllers (what
each controller name builds) are :mod:`agents.lib.registry`; the statistics and the report
:mod:`agents.lib.report`; here the cells, their cache and the command, in three steps:
:func:`plan` (which cells there are and which of them are cached), :func:`run` (the cells not
cached, here or on Ray) and :func:`report`.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lce_jump_env.control.policies import Policy, load_policy
from lce_jump_env.distributed import DistributedError, maybe_ray, ray_address

from .lib.cells import CELLS_FILE, merge_cells, read_cells, write_cells
from .lib.episodes import hold_steps_for, run_episodes
from .lib.registry import (
    CACHE_VERSION,
    CANNOT_LOAD,
    CASES,
    CONDITIONS,
    CONTROLLERS,
    DEFAULT_CASES,
    EVAL_SEED,
    MODELS_OF,
    PLANNER_ROBUSTNESS,
    ConstantPolicy,
    case_spec,
    controller_for,
    env_of,
    league_of,
    model_folders,
    tune,
    tune_key,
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


def run_cell(pol: Policy, case: str, cond: str, seeds: list[int]) -> dict[str, Any]:
    """The cell of ``pol`` on ``case`` under condition ``cond``: an episode per seed."""
    env_id, kw = env_of(case)
    spec = case_spec(case)
    hold = hold_steps_for(env_id, kw) if spec["metric"] == "success" else 0
    t0 = time.perf_counter()
    # the case's own env (a policy trained with shaping terms is judged on the case's reward)
    outs = run_episodes(pol, seeds, env_id=env_id, base_kwargs={**kw, **CONDITIONS[cond]},
                        hold_steps=hold)
    wall = time.perf_counter() - t0
    return {"episodes": [{k: _none_nan(v) for k, v in o.as_dict().items()} for o in outs],
            "wall_s": wall, "hold_steps": hold}


def remote_cell(name: str, case: str, tuned: dict[str, Any], models: str, cond: str,
                seeds: list[int]) -> dict[str, Any]:
    """:func:`run_cell` of controller ``name`` on a Ray worker: the policy rebuilt there (its
    model folder read from ``models``, a path every worker sees) and its outcomes the same as
    here, episode by episode."""
    import lce_jump_env  # noqa: F401 - registers the env ids on the worker

    pol, setting, _ = controller_for(name, case, tuned, Path(models))
    if pol is None:
        raise RuntimeError(f"{name} on {case}: {setting} (on the worker)")
    return run_cell(pol, case, cond, seeds)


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
# plan: which cells, which of them are cached
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Job:
    """A cell to compute: controller ``name`` on ``case`` under ``condition``, one episode per
    seed, stored under ``key``."""

    key: str
    case: str
    name: str
    condition: str
    seeds: list[int]
    setting: str
    policy: Policy
    tuned: dict[str, Any]

    @property
    def label(self) -> str:
        return f"{self.case}/{self.name}/{self.condition}"

    def arguments(self, models: Path, remote: bool) -> tuple:
        """The arguments of :func:`run_cell`, or on Ray those of :func:`remote_cell` (what
        rebuilds the policy on the worker)."""
        if remote:
            return (self.name, self.case, self.tuned, str(models.resolve()), self.condition,
                    self.seeds)
        return (self.policy, self.case, self.condition, self.seeds)


def cell_key(case: str, name: str, cond: str, fingerprint: str) -> str:
    """The cache key of a cell: ``v{CACHE_VERSION}/{case}/{name}/{cond}/{fingerprint}``, with
    ``/beating`` on the cases judged by success."""
    key = f"v{CACHE_VERSION}/{case}/{name}/{cond}/{fingerprint}"
    if case_spec(case)["metric"] == "success":
        # success needs a beating balloon: once a guard of the recorder (a lit coating within
        # 20 decisions), now the env's is_success (a light switch within max_cycle_time);
        # equal on these seeds (notes)
        key += "/beating"
    return key


def _cached(cache: dict[str, Any], key: str, seeds: list[int]) -> dict[str, Any] | None:
    """The cached cell of ``key`` if it holds these seeds, else None."""
    cell = cache.get(key)
    if cell is not None and not _valid_cell(cell, seeds):
        print(f"benchmark: cached cell {key} does not match these seeds or is malformed; "
              f"recomputing", file=sys.stderr)
        return None
    return cell


def _controller_names(args: argparse.Namespace, case: str) -> list[str]:
    """``--controllers``, or every registered name and every model folder of the case."""
    names = list(args.controllers or CONTROLLERS)
    if args.controllers is None:
        models = Path(args.models)
        found = {**model_folders(models, MODELS_OF.get(case, case)), **model_folders(models, case)}
        names += [n for n in found if n not in names]
    return names


def _conditions(args: argparse.Namespace, case: str, league: str) -> list[str]:
    """The conditions a controller runs: the planners' robustness (their CPU cost) on
    :data:`PLANNER_ROBUSTNESS` only."""
    if league == "planner" and case not in PLANNER_ROBUSTNESS:
        return [c for c in args.conditions if c == "nominal"]
    return list(args.conditions)


def _plan_controller(args: argparse.Namespace, case: str, name: str, tuned: dict[str, Any],
                     cache: dict[str, Any]) -> tuple[dict[str, Any], list[Job]]:
    """The record of controller ``name`` on ``case`` (setting, league, its cached cells; None
    for a cell to compute, with ``--report`` no entry; whether it applies to the case: else its
    setting says why not) and the jobs of its cells to compute."""
    pol, setting, fp = controller_for(name, case, tuned, Path(args.models))
    cr: dict[str, Any] = {"setting": setting, "league": league_of(name, pol), "cells": {},
                          "applies": pol is not None}
    if pol is None:
        if setting.startswith(CANNOT_LOAD):
            print(f"benchmark: {name} on {case} skipped: {setting}", file=sys.stderr)
        return cr, []
    seeds = list(range(EVAL_SEED, EVAL_SEED + args.seeds))
    if name == "mpc":
        seeds = seeds[:args.planner_seeds]
    jobs = []
    for cond in _conditions(args, case, cr["league"]):
        key = cell_key(case, name, cond, fp)
        cell = _cached(cache, key, seeds)
        if cell is None and args.report:
            continue  # not computed: left out of the report
        cr["cells"][cond] = cell
        if cell is None:
            jobs.append(Job(key, case, name, cond, seeds, setting, pol, tuned))
    return cr, jobs


def plan(args: argparse.Namespace, cache: dict[str, Any], save: Callable[[], None]
         ) -> tuple[dict[str, Any], list[Job]]:
    """The results to fill, ``{"cases": {case: {"tuned", "controllers": {name: {"setting",
    "league", "cells": {condition: cell}}}}}}`` with the cached cells in place, and the jobs
    of the cells that are not cached. A case not tuned yet is tuned here (:func:`tune`, cached);
    with ``--report`` such a case and the cells not cached are left out."""
    res: dict[str, Any] = {"cases": {}}
    jobs: list[Job] = []
    for case in args.cases:
        if args.report and tune_key(case) not in cache:
            continue  # never computed: not in the report
        tuned = tune(case, cache, save)
        controllers: dict[str, Any] = {}
        res["cases"][case] = {"tuned": tuned, "controllers": controllers}
        for name in _controller_names(args, case):
            controllers[name], todo = _plan_controller(args, case, name, tuned, cache)
            jobs += todo
    return res, jobs


# ----------------------------------------------------------------------------------------------
# run: the cells not cached
# ----------------------------------------------------------------------------------------------
def run(res: dict[str, Any], jobs: list[Job], ex: Any, cache: dict[str, Any],
        save: Callable[[], None], models: Path) -> None:
    """Compute the jobs' cells on the executor ``ex`` (in order here, as Ray tasks in any order
    on a cluster), each into ``res`` and ``cache``, the cache saved after each."""
    from tqdm import tqdm

    remote = ex.name != "local"
    total = sum(len(cr["cells"]) for c in res["cases"].values()
                for cr in c["controllers"].values())
    fn = remote_cell if remote else run_cell
    with tqdm(total=total, initial=total - len(jobs), desc="benchmark cells", unit="cell") as bar:
        for k, cell in ex.imap(fn, (j.arguments(models, remote) for j in jobs)):
            job = jobs[k]
            cell["setting"] = job.setting
            cache[job.key] = cell
            res["cases"][job.case]["controllers"][job.name]["cells"][job.condition] = cell
            save()
            bar.set_description(job.label)
            bar.update()


# ----------------------------------------------------------------------------------------------
# report
# ----------------------------------------------------------------------------------------------
def compare_with_best_constant(res: dict[str, Any]) -> None:
    """Each controller's paired comparison against the best constant, by condition (its cells
    cover every seed), as ``vs_best_constant`` of its record."""
    for case, c in res["cases"].items():
        base = c["controllers"].get("best_constant", {}).get("cells", {})
        metric = case_spec(case)["metric"]
        for name, cr in c["controllers"].items():
            if name != "best_constant":
                cr["vs_best_constant"] = {cond: compare(cell, base[cond], metric)
                                          for cond, cell in cr["cells"].items() if cond in base}


def report(res: dict[str, Any], args: argparse.Namespace, command: str, wall: float) -> None:
    """Write ``benchmark.md``, ``benchmark.csv`` and the figures into ``--out``; print the goals."""
    compare_with_best_constant(res)
    out = Path(args.out)
    write_outputs(res, out, command, args.seeds, args.planner_seeds, args.conditions, wall,
                  Path(args.models))
    print(f"benchmark: wrote {out / 'benchmark.md'} and {out / 'benchmark.csv'} "
          f"({wall:.0f} s)")
    for line in goals(res)[2:-1]:
        print(line)


# ----------------------------------------------------------------------------------------------
# the command
# ----------------------------------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m agents.benchmark", description=__doc__.split("\n")[0])
    ap.add_argument("--cases", nargs="+", default=list(DEFAULT_CASES), choices=list(CASES),
                    help="the benchmark cases (an env id and its kwargs each; default: all)")
    ap.add_argument("--controllers", nargs="+", default=None,
                    help=f"controller names (default: {', '.join(CONTROLLERS)} and every trained "
                         f"model folder <models>/<name>_<case>)")
    ap.add_argument("--seeds", type=int, default=200, help="evaluation seeds per cell")
    ap.add_argument("--planner-seeds", type=int, default=200,
                    help="seeds for the sampling planner mpc (the first of the same list; fewer "
                         "for a quick look: about 3 s of CPU per episode)")
    ap.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    ap.add_argument("--models", default="lce_jump_env/models")
    ap.add_argument("--out", default="docs")
    ap.add_argument("--cache", default=CELLS_FILE,
                    help="the cells file (.json or .json.gz; default: the committed one)")
    ap.add_argument("--fresh", action="store_true", help="ignore the cache")
    ap.add_argument("--report", action="store_true",
                    help="compute nothing: rebuild the report from the cells in --cache")
    ap.add_argument("--merge", nargs="+", metavar="CELLS", default=None,
                    help="only add the cells of these cells files (from other machines or "
                         "runs) to --cache, and exit; a cell whose outcomes differ is an error")
    ap.add_argument("--ray", metavar="ADDRESS", default=None,
                    help="run the cells as Ray tasks on the cluster at ADDRESS ('local': a Ray "
                         "started for this run; default $LCE_RAY_ADDRESS, else here); the same "
                         "outcomes, episode by episode (needs pip install -e '.[ray]')")
    ap.add_argument("--scaling", action="store_true",
                    help="only print how a cell's wall time grows with its seeds, and exit")
    ap.add_argument("--training", action="store_true",
                    help="only print the training time of every model folder in --models, "
                         "against the 60-minute budget of a policy, and exit")
    return ap


def _check(ap: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse bad numbers and an --out that cannot be written; add the nominal condition."""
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


def merge(args: argparse.Namespace) -> int:
    """``--merge``: the cells of each file added to ``--cache`` (written once, at the end)."""
    cache_p = Path(args.cache)
    cache = load_cache(cache_p, False) if cache_p.is_file() else {}
    cache.setdefault("version", CACHE_VERSION)
    try:
        for f in args.merge:
            added, same = merge_cells(cache, read_cells(f), name=f)
            print(f"benchmark: {f}: {added} cells added, {same} already in {cache_p}")
    except (ValueError, OSError) as e:
        print(f"benchmark: error: {e}; {cache_p} is unchanged", file=sys.stderr)
        return 2
    write_cells(cache_p, cache)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    args = ap.parse_args(argv)
    if args.training:
        if not Path(args.models).is_dir():
            ap.error(f"--models {args.models}: no such folder of trained models")
        print("\n".join(training_lines(Path(args.models))))
        return 0
    import lce_jump_env  # noqa: F401 - registers the env ids

    if args.scaling:
        print("\n".join(scaling(Path(args.models))))
        return 0
    _check(ap, args)
    if args.merge:
        return merge(args)
    cache_p = Path(args.cache)
    cache_p.parent.mkdir(parents=True, exist_ok=True)
    cache = load_cache(cache_p, args.fresh)
    cache["version"] = CACHE_VERSION

    def save() -> None:
        if not args.report:
            write_cells(cache_p, cache)

    t_start = time.perf_counter()
    try:
        with maybe_ray(ray_address(args.ray)) as ex:
            if ex.name != "local":
                print(f"benchmark: on Ray ({ray_address(args.ray)}): {ex.cpus} CPU(s), one task "
                      f"per cell", file=sys.stderr)
            res, jobs = plan(args, cache, save)
            run(res, jobs, ex, cache, save, Path(args.models))
    except DistributedError as e:
        print(f"benchmark: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        save()
        print("\nbenchmark: interrupted; finished cells are in the cache, rerun to resume",
              file=sys.stderr)
        return 130
    cmd = "python -m agents.benchmark" + ("" if argv is None and len(sys.argv) <= 1 else " " + " ".join(
        sys.argv[1:] if argv is None else argv))
    report(res, args, cmd, time.perf_counter() - t_start)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
