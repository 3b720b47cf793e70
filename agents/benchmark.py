"""Benchmark of chaos-control policies: classical controllers against trained PPO and SAC.

    python -m agents.benchmark [--tasks periodic period2 period2_cycle height ...] [--seeds 20]
        [--models agents/models] [--out docs] [--cache runs/benchmark_cache.json] [--fresh]
        [--no-orbits]

For each task and controller, one episode on each of ``--seeds`` fixed evaluation seeds
(``EVAL_SEED ..``); tuning (the constant sweep, the feedback gain, the OGY fit) uses other seeds
(``TUNE_SEED ..``). Per cell: success rate (Wilson 95 % interval) and, with 95 % bootstrap
intervals over seeds, returns until stabilised (stabilised seeds only), mean Poincare-return
error (second half of the episode), mean apex height and control effort (mean ``a**2``).
Writes ``<out>/benchmark.csv``, ``<out>/benchmark.md`` and ``<out>/figures/benchmark_*.png``.
Finished cells are cached in ``--cache`` so an interrupted run resumes where it stopped.

Controllers: ``uncontrolled``, ``random``, ``best_constant`` (the sweep's best return),
``apex_constant`` (height tasks: the sweep's highest apex), ``delayed_feedback`` (Pyragas),
``ogy`` (the apex-height return map), ``ogy_section`` (cycle variant: LQR on the full section
map of the h = 2.505 orbit), ``mpc`` (the model-based planner of :mod:`agents.mpc`, a
reference for what the band allows, not counted as classical in the goals; 5 min of CPU per
cell), ``fvi`` (cycle variant, period 1: model-based RL, a value from fitted value iteration used
by one-step lookahead on the simulator, :mod:`agents.fvi`), ``ppo`` and ``sac``.

Trained policies are read from ``<models>/<algo>_<task>/`` (``model.zip``, ``vecnormalize.pkl``,
``config.yaml``, ``meta.json``); a missing one is reported as not trained.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from .controllers import (Batch, Constant, DelayedFeedback, OGYController, PolicyController,
                          RandomController, collect_returns, fit_return_map, rollout)
from .imitate import expert_for
from .metrics import episode_metrics, mean_ci, wilson_ci
from .mpc import PERIODIC_TARGET
from .train import task_of, task_targets

EVAL_SEED = 20_000
TUNE_SEED = 900
N_TUNE = 16

#: benchmark task -> env id it runs on (trained policies: ``<models>/<algo>_<task>/``)
TASK_ENVS = {"periodic": "LCEBalloonJump-v0", "height": "LCEBalloonJumpHeight-v0",
             "chaotic": "LCEBalloonJumpChaotic-v0", "target_height": "LCEBalloonJumpTargetHeight-v0",
             "period2": "LCEBalloonJumpPeriod2-v0", "period2_cycle": "LCEBalloonJumpCycle-v0",
             "period1_cycle": "LCEBalloonJumpCycle-v0", "height_cycle": "LCEBalloonJumpCycle-v0"}
#: env kwargs over the registration, for the tasks that need them
TASK_KWARGS: dict[str, dict[str, Any]] = {"period2_cycle": {"task_kwargs": {"period": 2}},
                                          "height_cycle": {"task": "height"}}
#: the tasks run by default (the ``_cycle`` ones take one decision per beating cycle)
DEFAULT_TASKS = ("periodic", "period1_cycle", "period2", "period2_cycle", "height", "height_cycle",
                 "chaotic", "target_height")


def env_of(task: str) -> tuple[str, dict[str, Any]]:
    """``(env_id, env_kwargs)`` of a benchmark task."""
    return TASK_ENVS[task], dict(TASK_KWARGS.get(task, {}))
CONTROLLERS = ("uncontrolled", "random", "best_constant", "apex_constant", "delayed_feedback", "ogy",
               "ogy_section", "mpc", "fvi", "ppo", "sac")
#: the learned controllers the goals count as RL: model-free (SB3) and model-based (agents.fvi)
RL_CONTROLLERS = ("ppo", "sac", "fvi")
#: the model-based MPC per task: (apex height it targets, weight of repeating returns, candidates)
MPC_TASKS: dict[str, tuple[float | None, float, int]] = {
    "periodic": (PERIODIC_TARGET, 1.0, 128), "period1_cycle": (PERIODIC_TARGET, 1.0, 128),
    "height": (None, 0.0, 64), "height_cycle": (None, 0.0, 64),
    "period2": (None, 1.0, 64), "period2_cycle": (None, 1.0, 64),
    "target_height": (None, 0.0, 64), "chaotic": (None, 0.0, 64)}
#: controllers run only on some tasks
ONLY_ON = {"apex_constant": ("height", "height_cycle"), "mpc": tuple(MPC_TASKS),
           "ogy_section": ("period1_cycle",), "fvi": ("period1_cycle",)}
CONST_GRID = np.round(np.linspace(-1, 1, 11), 3)
GAIN_GRID = (-2.0, -1.0, -0.5, -0.2, 0.2, 0.5, 1.0, 2.0)
COLUMNS = ("success", "returns_to_stabilise", "return_error", "apex_mean", "control_effort",
           "episode_return")


def _mean_return(task: str, factory, seed: int, n: int, apex: dict | None = None) -> float:
    """Mean episode return of ``factory``'s controller; ``apex[key] = mean apex height``."""
    env_id, kw = env_of(task)
    eps = rollout(env_id, Batch(factory, n), seed, n, kw)
    if apex is not None:
        apex["last"] = float(np.mean([e.apex.mean() for e in eps if e.apex.size]))
    return float(np.mean([e.ret for e in eps]))


def tune(task: str, cache: dict[str, Any], save) -> dict[str, Any]:
    """Tune the classical controllers of ``task`` on the tuning seeds (cached)."""
    key = f"tune2/{task}"
    if key in cache:
        return cache[key]
    env_id, kw = env_of(task)
    period, _, _ = task_targets(task_of(env_id, kw))
    out: dict[str, Any] = {}
    from tqdm import tqdm

    bar = tqdm(total=len(CONST_GRID) + len(GAIN_GRID) + 3, desc=f"tuning {task}", leave=False)
    sweep, apex, last = {}, {}, {}
    for a in CONST_GRID:
        sweep[float(a)] = _mean_return(task, lambda a=a: Constant(float(a)), TUNE_SEED, N_TUNE, last)
        apex[float(a)] = last["last"]
        bar.update()
    out["constant_sweep"] = sweep
    out["constant_apex"] = apex
    out["best_constant"] = max(sweep, key=sweep.get)
    out["apex_constant"] = max(apex, key=apex.get)
    gains = {}
    for g in GAIN_GRID:
        gains[g] = _mean_return(task, lambda g=g: DelayedFeedback(g, period), TUNE_SEED, N_TUNE)
        bar.update()
    out["gain_sweep"] = gains
    out["best_gain"] = max(gains, key=gains.get)
    H, U = collect_returns(env_id, TUNE_SEED + 100, 32, amp=0.3, env_kwargs=kw)
    bar.update()
    fits = []
    for m in (1, 2):
        try:
            mdl = fit_return_map(H, U, m=m, radius=0.6)
        except ValueError:
            continue
        r = _mean_return(task, lambda mdl=mdl: OGYController(mdl, window=0.6), TUNE_SEED, N_TUNE)
        fits.append((r, mdl))
        bar.update()
    bar.close()
    if fits:
        r, mdl = max(fits, key=lambda x: x[0])
        out["ogy_model"] = {"h_star": mdl.h_star, "a": list(mdl.a), "g": mdl.g, "g_prev": mdl.g_prev,
                            "resid": mdl.resid, "n_points": mdl.n_points, "tune_return": r}
    cache[key] = out
    save()
    return out


def controller_for(name: str, task: str, tuned: dict[str, Any], models: Path, n: int):
    """The batch controller ``name`` for ``task``, or ``(None, reason)``."""
    env_id, kw = env_of(task)
    period, _, _ = task_targets(task_of(env_id, kw))
    if name == "uncontrolled":
        return Batch(lambda: Constant(0.0), n), "a = 0"
    if name == "random":
        return Batch(RandomController, n), "U(-1, 1)"
    if name == "best_constant":
        a = tuned["best_constant"]
        return Batch(lambda: Constant(a), n), f"a = {a:+.1f}"
    if name == "apex_constant":
        a = tuned["apex_constant"]
        return Batch(lambda: Constant(a), n), f"a = {a:+.1f} (highest tuning apex)"
    if name == "delayed_feedback":
        g = tuned["best_gain"]
        return Batch(lambda: DelayedFeedback(g, period), n), f"K = {g:g}, k = {period}"
    if name == "ogy":
        if "ogy_model" not in tuned:
            return None, "no return-map fit"
        from .controllers import ReturnMap

        m = tuned["ogy_model"]
        mdl = ReturnMap(m["h_star"], tuple(m["a"]), m["g"], m["g_prev"], m["resid"], m["n_points"])
        return Batch(lambda: OGYController(mdl, window=0.6), n), \
            f"h* = {mdl.h_star:.3f}, m = {mdl.m}, fit RMS {mdl.resid:.2f}"
    if name == "ogy_section":
        from .controllers import SectionOGY, section_model

        mdl = section_model(env_id)
        return Batch(lambda: SectionOGY(mdl, window=1.0), n), \
            (f"LQR on (y, ydot, r, phi) at r max, h* = 2.505, |u| <= 1, "
             f"K = [{', '.join(f'{k:.0f}' for k in mdl.K)}]")
    if name == "mpc":
        h, w_pair, cand = MPC_TASKS[task]
        c = expert_for(env_id, kw, h, cand, w_pair=w_pair)
        target = f", target h = {h:g}" if h is not None else ""
        return c, (f"CEM, {cand} candidates x {c.cfg.iters} iterations, {c.cfg.horizon} cycles "
                   f"ahead{target}")
    if name == "fvi":
        from .fvi import FVIController

        d = models / f"fvi_{task}"
        if not (d / "model.json").is_file():
            return None, f"not trained ({d}/model.json missing)"
        meta = json.loads((d / "meta.json").read_text()) if (d / "meta.json").is_file() else {}
        ctrl = FVIController.load(d)
        best = max(meta.get("rounds", [{}]), key=lambda r: r.get("eval_success", -1))
        return ctrl, (f"one-step lookahead ({len(ctrl.cands)} actions x 1 beat on the simulator) "
                      f"on a value from fitted value iteration, round {best.get('round', '?')} of "
                      f"{len(meta.get('rounds', []))}, "
                      f"{meta.get('wall_seconds_total', float('nan')) / 60:.1f} min")
    d = models / f"{name}_{task}"
    if not (d / "model.zip").is_file():
        return None, f"not trained ({d}/model.zip missing)"
    meta = json.loads((d / "meta.json").read_text()) if (d / "meta.json").is_file() else {}
    return PolicyController(d, name), (f"{meta.get('num_timesteps', '?')} steps, "
                                       f"{meta.get('wall_seconds_total', float('nan')) / 60:.1f} min")


def evaluate_cell(task: str, name: str, ctrl, n: int) -> list[dict[str, float]]:
    env_id, kw = env_of(task)
    t = task_of(env_id, kw)
    period, tol, window = task_targets(t)
    eps = rollout(env_id, ctrl, EVAL_SEED, n, kw)
    out = []
    for e in eps:
        m = episode_metrics(e.apex, e.actions, period=period, tol=tol, window=window,
                            episode_return=e.ret, success=e.success if t.has_success else None)
        if not t.has_success:
            m["success"] = math.nan
        m["seed"] = e.seed
        m["sim_failed"] = float(e.sim_failed)
        out.append(m)
    return out


def summarise(rows: list[dict[str, float]]) -> dict[str, tuple[float, float, float]]:
    s: dict[str, tuple[float, float, float]] = {}
    succ = np.array([r["success"] for r in rows], float)
    if np.isfinite(succ).any():
        k = int(np.nansum(succ))
        s["success"] = wilson_ci(k, int(np.isfinite(succ).sum()))
    else:
        s["success"] = (math.nan, math.nan, math.nan)
    for c in COLUMNS[1:]:
        m, lo, hi, _ = mean_ci([r[c] for r in rows])
        s[c] = (m, lo, hi)
    return s


def _fmt(v: tuple[float, float, float], pct: bool = False, nd: int = 2) -> str:
    m, lo, hi = v
    if not math.isfinite(m):
        return "n/a"
    if pct:
        return f"{100 * m:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"
    return f"{m:.{nd}f} [{lo:.{nd}f}, {hi:.{nd}f}]"


def plots(cells: dict[str, dict[str, Any]], tasks: list[str], out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = []
    out.mkdir(parents=True, exist_ok=True)
    for metric, fname, label in (("success", "benchmark_success.png", "success rate"),
                                 ("apex_mean", "benchmark_apex.png", "mean apex height"),
                                 ("return_error", "benchmark_return_error.png",
                                  "mean Poincare-return error")):
        shown = [t for t in tasks if any(  # tasks with no success rate get no success panel
            math.isfinite(cells[f"{t}/{c}"]["summary"][metric][0]) for c in CONTROLLERS
            if cells.get(f"{t}/{c}", {}).get("summary"))]
        if not shown:
            continue
        ncol = min(len(shown), 4)
        nrow = -(-len(shown) // ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 3.4 * nrow), squeeze=False)
        for ax in axes.flat[len(shown):]:
            ax.set_visible(False)
        for ax, task in zip(axes.flat, shown):
            names = [c for c in CONTROLLERS if cells.get(f"{task}/{c}", {}).get("summary")]
            vals = [cells[f"{task}/{c}"]["summary"][metric] for c in names]
            m = np.array([v[0] for v in vals])
            err = np.array([[max(v[0] - v[1], 0), max(v[2] - v[0], 0)] for v in vals]).T
            ax.bar(range(len(names)), np.nan_to_num(m), yerr=np.nan_to_num(err), capsize=3,
                   color="tab:blue")
            ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=8)
            ax.set_title(task, fontsize=10)
            ax.set_ylabel(label, fontsize=8)
        fig.tight_layout()
        fig.savefig(out / fname, dpi=90)
        plt.close(fig)
        figs.append(fname)
    return figs


def goals(cells: dict[str, Any], tasks: list[str]) -> list[str]:
    """The issue's goals, judged from the table."""

    def get(task: str, c: str, k: str) -> float:
        cell = cells.get(f"{task}/{c}")
        return cell["summary"][k][0] if cell and cell.get("summary") else math.nan

    out = ["## Goals", ""]
    classical = ("uncontrolled", "random", "best_constant", "delayed_feedback", "ogy", "ogy_section")
    for goal, group in (("periodic (k = 1)", ("periodic", "period1_cycle")),
                        ("period 2 (k = 2)", ("period2", "period2_cycle"))):
        group = [t for t in group if t in tasks]
        if not group:
            continue
        rl = {f"{c} on {t}": get(t, c, "success") for t in group for c in RL_CONTROLLERS}
        rl = {k: v for k, v in rl.items() if math.isfinite(v)}
        cl = {f"{c} on {t}": get(t, c, "success") for t in group for c in classical}
        best_rl = max(rl.values(), default=math.nan)
        best_cl = max(cl.values(), default=math.nan)
        ok = best_rl >= 0.9 and best_rl > best_cl
        rl_s = ", ".join(f"{k} {100 * v:.0f} %" for k, v in rl.items()) or "no trained policy"
        which = max(cl, key=cl.get) if cl else "-"
        mpc = {t: get(t, "mpc", "success") for t in group}
        mpc_s = ", ".join(f"{t} {100 * v:.0f} %" for t, v in mpc.items() if math.isfinite(v))
        best_name = max(rl, key=rl.get) if rl else ""
        if best_name.startswith("fvi"):
            rl_s += ("; fvi is model-based RL: its learned value is used through a one-step "
                     "lookahead on the simulator, where ppo and sac act from the observation alone")
        out.append(f"- {goal}: best RL success rate {100 * best_rl:.0f} % ({rl_s}); best classical "
                   f"{100 * best_cl:.0f} % ({which}). Goal (>= 90 % and better than classical): "
                   f"**{'reached' if ok else 'not reached'}**."
                   + (f" The model-based planner (mpc, not counted as classical): {mpc_s}."
                      if mpc_s else ""))
    group = [t for t in ("height", "height_cycle") if t in tasks]
    if group:
        rl = {f"{c} on {t}": get(t, c, "apex_mean") for t in group for c in ("ppo", "sac")}
        rl = {k: v for k, v in rl.items() if math.isfinite(v)}
        best_name = max(rl, key=rl.get) if rl else "-"
        best = rl.get(best_name, math.nan)
        by_ret = get("height", "best_constant", "apex_mean")
        by_apex = max(get(t, "apex_constant", "apex_mean") for t in group)
        rl_s = ", ".join(f"{k} {v:.2f}" for k, v in rl.items()) or "no trained policy"
        def ci(task: str, c: str) -> tuple[float, float, float]:
            cell = cells.get(f"{task}/{c}")
            return cell["summary"]["apex_mean"] if cell and cell.get("summary") else (math.nan,) * 3

        apex_task = max(group, key=lambda t: get(t, "apex_constant", "apex_mean"))
        sep = ""
        if rl:
            b_lo = ci(best_name.split(" on ")[1], best_name.split(" on ")[0])[1]
            c_hi = ci(apex_task, "apex_constant")[2]
            sep = (f" The 95 % intervals of {best_name} and the highest-apex constant "
                   + ("do not overlap." if b_lo > c_hi else "overlap: the lead is within the "
                      "seeds' scatter."))
        out.append(f"- height: RL mean apex height {rl_s}; best constant intensity by return "
                   f"(best_constant on height) {by_ret:.2f}, by apex height (apex_constant) "
                   f"{by_apex:.2f}. Goal (RL above the best constant, point estimates): "
                   f"**{'reached' if best > by_ret else 'not reached'}** against the best-return "
                   f"constant, **{'reached' if best > by_apex else 'not reached'}** against the "
                   f"highest-apex constant.{sep}"
                   + "".join(f" The planner (mpc) on {t}: {get(t, 'mpc', 'apex_mean'):.2f}."
                             for t in group if math.isfinite(get(t, "mpc", "apex_mean"))))
    return out + [""]


def retrain_lines(models: Path) -> list[str]:
    out = ["## Trained policies", "",
           "| policy | steps | training wall time | retrain with |", "|---|---|---|---|"]
    for d in sorted(models.glob("*_*")):
        if not (d / "meta.json").is_file():
            continue
        meta = json.loads((d / "meta.json").read_text())
        cmd = (d / "command.txt").read_text().strip().splitlines()[0] if (d / "command.txt").is_file() else "?"
        if meta.get("algo") == "fvi":  # rounds of fitted value iteration, not SB3 steps
            rounds = meta.get("rounds", [])
            cmd = "` then `".join(meta.get("commands", ["?"]))  # a run continued by a rerun
            out.append(f"| `{d.name}` | {len(rounds)} rounds, {rounds[-1]['states'] if rounds else 0} "
                       f"states | {meta.get('wall_seconds_total', float('nan')) / 60:.1f} min | "
                       f"`{cmd}` |")
            continue
        out.append(f"| `{d.name}` | {meta.get('num_timesteps')} | "
                   f"{meta.get('wall_seconds_total', float('nan')) / 60:.1f} min | `{cmd}` |")
    return out + ["", "Each SB3 policy is the run's best model by evaluation return (seeds 10000 "
                  "..) with its `VecNormalize` statistics; `fvi_*` is the round with the best "
                  "evaluation success rate on the same seeds. Wall times were measured on the project's "
                  "2-core CPU, shared with other jobs.", ""]


#: intensities of the period-1 orbit search (the band's ends, its middle and two more)
ORBIT_I = (0.46, 0.47, 0.49, 0.51, 0.53, 0.56)


def orbit_lines(rows: list[str] | None) -> list[str]:
    if not rows:
        return []
    return ["## Period-1 jumping orbits in the band", "",
            "Found by `python -m agents.orbit_search --I " + " ".join(f"{I:g}" for I in ORBIT_I) +
            "` (run by the benchmark): fixed points of the map from one maximum of r to the m-th "
            "next at a constant intensity, whose apexes all have the same height (period-1 "
            "jumping, |h_n - h_(n-1)| = 0), with their Floquet multipliers; for each stable one "
            "the env (`LCEBalloonJump-v0`) is started on the orbit and the constant action of its "
            "intensity held for one episode. The search (Newton from the closest returns of a long "
            "uncontrolled run and from a grid) is not exhaustive: an orbit missing from a row may "
            "still exist.", ""] + rows + [""]


def write_outputs(cells: dict[str, Any], tasks: list[str], tuned: dict[str, Any], out: Path,
                  n: int, command: str, models_dir: str = "agents/models",
                  orbits: list[str] | None = None) -> None:
    rows = []
    for task in tasks:
        for c in CONTROLLERS:
            cell = cells.get(f"{task}/{c}")
            if cell is None:
                continue
            r = {"task": task, "controller": c, "n_seeds": len(cell.get("episodes", [])),
                 "setting": cell["setting"]}
            for k, v in (cell.get("summary") or {}).items():
                r[k], r[k + "_lo"], r[k + "_hi"] = v
            rows.append(r)
    fields = ["task", "controller", "n_seeds", "setting"] + [
        f"{k}{s}" for k in COLUMNS for s in ("", "_lo", "_hi")]
    with open(out / "benchmark.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)
    figs = plots(cells, tasks, out / "figures")
    lines = ["# Chaos-control benchmark", "",
             f"Generated by `{command}` (all numbers below come from it; "
             f"`docs/benchmark.csv` has the same table with the interval ends).", "",
             f"Protocol: one episode (800 decisions of 0.5 time units, 400 time units; for the "
             f"`_cycle` tasks 120 decisions of one beating cycle each, about 406 time units) on each of "
             f"{n} fixed evaluation seeds ({EVAL_SEED} .. {EVAL_SEED + n - 1}); tuning uses seeds "
             f"{TUNE_SEED} .. {TUNE_SEED + N_TUNE - 1} (and {TUNE_SEED + 100} .. for the OGY fit); "
             "RL evaluation during training used seeds 10000 ... Intervals are 95 %: Wilson for "
             "the success rate, percentile bootstrap over seeds otherwise. `returns to stabilise` "
             "averages over the stabilised seeds only; `return error` is the mean "
             "|h_n - h_(n-k)| over the second half of the episode; effort is the mean a^2.", ""]
    for task in tasks:
        env_id, kw = env_of(task)
        desc = f"`{env_id}`" + (f" with `{json.dumps(kw)}`" if kw else "")
        lines += [f"## {task} ({desc})", "",
                  "| controller | setting | success | returns to stabilise | return error | "
                  "mean apex height | control effort | episode return |",
                  "|---|---|---|---|---|---|---|---|"]
        for c in CONTROLLERS:
            cell = cells.get(f"{task}/{c}")
            if cell is None:
                continue
            if cell.get("summary") is None:
                lines.append(f"| {c} | {cell['setting']} | " + " | ".join(["-"] * 6) + " |")
                continue
            s = cell["summary"]
            lines.append(f"| {c} | {cell['setting']} | {_fmt(s['success'], pct=True)} | "
                         f"{_fmt(s['returns_to_stabilise'], nd=1)} | {_fmt(s['return_error'])} | "
                         f"{_fmt(s['apex_mean'])} | {_fmt(s['control_effort'], nd=3)} | "
                         f"{_fmt(s['episode_return'], nd=1)} |")
        t = tuned.get(task, {})
        if t:
            sweep = ", ".join(f"{float(a):+.1f}: {r:.1f}" for a, r in t["constant_sweep"].items())
            lines += ["", f"Constant sweep (action: mean tuning return): {sweep}."]
            if "constant_apex" in t:
                ap = ", ".join(f"{float(a):+.1f}: {h:.2f}" for a, h in t["constant_apex"].items())
                lines += [f"Constant sweep (action: mean tuning apex height): {ap}."]
            gs = ", ".join(f"{float(g):g}: {r:.1f}" for g, r in t["gain_sweep"].items())
            lines += [f"Delayed-feedback gain sweep: {gs}."]
            if "ogy_model" in t:
                m = t["ogy_model"]
                lines += [f"OGY return-map fit: h* = {m['h_star']:.3f}, a = "
                          f"{[round(x, 3) for x in m['a']]}, g = {m['g']:.3f}, g_prev = "
                          f"{m['g_prev']:.3f}, RMS residual {m['resid']:.3f} on {m['n_points']} points."]
        lines.append("")
    notes = Path(__file__).with_name("benchmark_notes.md")
    lines += goals(cells, tasks)
    if notes.is_file():
        lines += [notes.read_text().rstrip(), ""]
    lines += orbit_lines(orbits) + retrain_lines(Path(models_dir))
    lines += ["## Figures", ""] + [f"![{f}](figures/{f})" for f in figs] + [""]
    (out / "benchmark.md").write_text("\n".join(lines))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.benchmark", description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", nargs="+", default=list(DEFAULT_TASKS), choices=list(TASK_ENVS))
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), choices=CONTROLLERS)
    ap.add_argument("--seeds", type=int, default=20, help="evaluation seeds per cell")
    ap.add_argument("--models", default="agents/models")
    ap.add_argument("--out", default="docs")
    ap.add_argument("--cache", default="runs/benchmark_cache.json")
    ap.add_argument("--fresh", action="store_true", help="ignore the cache")
    ap.add_argument("--no-orbits", action="store_true", help="skip the period-1 orbit search")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error("--seeds must be >= 1")
    cache_path = Path(args.cache)
    cache: dict[str, Any] = {}
    if cache_path.is_file() and not args.fresh:
        cache = json.loads(cache_path.read_text())

    def save() -> None:
        cache_path.parent.mkdir(parents=True, exist_ok=True)
        cache_path.write_text(json.dumps(cache))

    from tqdm import tqdm

    models, out = Path(args.models), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cells: dict[str, Any] = {}
    tuned: dict[str, Any] = {}
    todo = [(t, c) for t in args.tasks for c in args.controllers if t in ONLY_ON.get(c, (t,))]
    t0 = time.time()
    try:
        for task, name in tqdm(todo, desc="benchmark"):
            tuned[task] = tune(task, cache, save)
            key = f"cell/{task}/{name}/{args.seeds}"
            ctrl, setting = controller_for(name, task, tuned[task], models, args.seeds)
            if ctrl is None:
                cells[f"{task}/{name}"] = {"setting": setting, "summary": None}
                continue
            if key not in cache or (name in ("mpc", "fvi", "ppo", "sac")
                                    and cache[key].get("setting") != setting):
                cache[key] = {"setting": setting, "episodes": evaluate_cell(task, name, ctrl, args.seeds)}
                save()
            cell = dict(cache[key])
            cell["summary"] = summarise(cell["episodes"])
            cells[f"{task}/{name}"] = cell
    except KeyboardInterrupt:
        print(f"interrupted; finished cells are cached in {cache_path}; rerun to resume",
              file=sys.stderr)
        return 130
    orbits = None
    if "periodic" in args.tasks and not args.no_orbits:
        if "orbits" not in cache:
            from .orbit_search import table

            cache["orbits"] = table(ORBIT_I)
            save()
        orbits = cache["orbits"]
    cmd = "python -m agents.benchmark " + " ".join(argv if argv is not None else sys.argv[1:])
    write_outputs(cells, args.tasks, tuned, out, args.seeds, cmd.strip(), args.models, orbits)
    print(f"wrote {out / 'benchmark.md'} and {out / 'benchmark.csv'} in {time.time() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
