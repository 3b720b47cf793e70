"""Benchmark of chaos-control policies: paired tests on many seeds, robustness, two leagues.

    python -m agents.benchmark [--tasks ...] [--seeds 200] [--planner-seeds 20]
        [--conditions nominal noise_1e-4 noise_1e-3 no_phi mismatch] [--controllers ...]
        [--models agents/models] [--out docs] [--cache runs/benchmark_cache.json] [--fresh]

Every controller runs one episode on each evaluation seed (``EVAL_SEED ..``; the sampling
planner ``mpc`` on the first ``--planner-seeds`` of them), through :mod:`agents.episodes`: all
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
Finished cells are cached in ``--cache`` (keyed by the controller's files, so a retrained model
is re-evaluated); an interrupted run resumes where it stopped, a corrupt cache is set aside
with a warning. Writes ``<out>/benchmark.md``, ``<out>/benchmark.csv`` (one row per cell and
condition) and ``<out>/figures/benchmark_*.png``.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from lce_jump_env.distributed import DistributedError, maybe_ray, ray_address

from .lib.controllers import (Constant, DelayedFeedback, OGYController, RandomController, ReturnMap,
                          collect_returns, fit_return_map)
from .lib.episodes import hold_steps_for, run_episodes
from .lib.metrics import mean_ci
from .lib.policies import ControllerPolicy, PlannerPolicy, Policy, load_policy
from .lib.stats import mcnemar, paired_bootstrap, wilson_ci

EVAL_SEED = 20_000
TUNE_SEED = 900
N_TUNE = 32
CACHE_VERSION = 3

#: benchmark task -> (env id, env kwargs over its registration)
TASKS: dict[str, tuple[str, dict[str, Any]]] = {
    "periodic": ("LCEBalloonJump-v0", {}),
    "period1_cycle": ("LCEBalloonJumpCycle-v0", {}),
    "coating": ("LCEBalloonJumpCoating-v0", {}),
    "dual": ("LCEBalloonJumpDual-v0", {}),
    "period2": ("LCEBalloonJumpPeriod2-v0", {}),
    "period2_cycle": ("LCEBalloonJumpCycle-v0", {"task_kwargs": {"period": 2}}),
    "height": ("LCEBalloonJumpHeight-v0", {}),
    "height_cycle": ("LCEBalloonJumpCycle-v0", {"task": "height"}),
    "chaotic": ("LCEBalloonJumpChaotic-v0", {}),
    "target_height": ("LCEBalloonJumpTargetHeight-v0", {}),
    "hold": ("LCEBalloonJumpHold-v0", {}),
    "capture": ("LCEBalloonJumpCapture-v0", {}),
}
#: tasks that evaluate the controllers trained for another (same env, other starts)
MODELS_OF = {"hold": "period1_cycle", "capture": "period1_cycle"}
TASK_ENVS = {t: e for t, (e, _) in TASKS.items()}
DEFAULT_TASKS = tuple(TASKS)
#: robustness conditions: env options over the task's env
CONDITIONS: dict[str, dict[str, Any]] = {
    "nominal": {}, "noise_1e-4": {"obs_noise": 1e-4}, "noise_1e-3": {"obs_noise": 1e-3},
    "no_phi": {"observe_phi": False}, "mismatch": {"param_jitter": 0.02}}
CONDITION_LABELS = {"nominal": "nominal", "noise_1e-4": "noise 1e-4", "noise_1e-3": "noise 1e-3",
                    "no_phi": "phi unobserved", "mismatch": "+-2 % plant"}
CLASSICAL = ("uncontrolled", "random", "best_constant", "apex_constant", "delayed_feedback", "ogy",
             "ogy_section")
PLANNERS = ("fvi", "fvi_lqr", "mpc")
#: ``fvi_lqr``: ``fvi`` that hands over to the section LQR where the sensed state's scaled
#: cost-to-go ``q`` is below this (``q < 1``: the LQR's action lies inside the band)
FVI_HOLD_Q = 1.0
CONTROLLERS = CLASSICAL + ("ppo", "sac") + PLANNERS
#: the sampling planner per task: (apex height it targets, weight of repeating returns, candidates)
#: (on the cycle variants only: about 27 s of CPU per episode with the 240-beat extension)
MPC_TASKS: dict[str, tuple[float | None, float, int]] = {
    "period1_cycle": (2.505, 1.0, 128), "period2_cycle": (None, 1.0, 64),
    "height_cycle": (None, 0.0, 64)}
#: the tasks where the planners also run the robustness conditions (their CPU cost)
PLANNER_ROBUSTNESS = ("period1_cycle",)
ONLY_ON = {"apex_constant": ("height", "height_cycle"),
           "ogy_section": ("period1_cycle", "hold", "capture")}
ONE_D = ("delayed_feedback", "ogy", "ogy_section", "mpc")  # controllers of one action
CONST_GRID = np.round(np.linspace(-1, 1, 11), 3)
DUAL_GRID = [(a, b) for a in (-1.0, -0.5, 0.0, 0.5, 1.0) for b in (-1.0, -0.5, 0.0, 0.5, 1.0)]
GAIN_GRID = (-2.0, -1.0, -0.5, -0.2, 0.2, 0.5, 1.0, 2.0)


def env_of(task: str) -> tuple[str, dict[str, Any]]:
    """``(env_id, env_kwargs)`` of a benchmark task."""
    env_id, kw = TASKS[task]
    return env_id, json.loads(json.dumps(kw))


def task_spec(task: str) -> dict[str, Any]:
    """The task's kind, period, tolerance and primary metric."""
    import gymnasium as gym

    from lce_jump_env.tasks import make_task

    env_id, kw = env_of(task)
    full = {**(gym.spec(env_id).kwargs or {}), **kw}
    t = make_task(full.get("task", "periodic"), full.get("task_kwargs"))
    metric = {"height": "apex_mean", "chaotic": "episode_return"}.get(t.name, "success")
    return {"kind": t.name, "period": int(getattr(t, "period", 1)), "metric": metric,
            "act_dim": 2 if full.get("control") == "both" else 1,
            "cycle": full.get("decision", "fixed") == "cycle"}


# ----------------------------------------------------------------------------------------------
# tuning the classical controllers
# ----------------------------------------------------------------------------------------------
def _score(outs: list, metric: str) -> tuple[float, float]:
    """``(primary metric, mean return)`` of tuning episodes: the best is the largest pair
    (on the success tasks, the most successes and, among equals, the best return)."""
    ret = float(np.mean([o.episode_return for o in outs]))
    if metric == "success":
        return float(np.mean([bool(o.success) for o in outs])), ret
    return float(np.nanmean([getattr(o, metric) for o in outs])), ret


def _best(sweep: dict[str, list[float]]) -> str:
    return max(sweep, key=lambda k: tuple(sweep[k]))


def tune(task: str, cache: dict[str, Any], save: Callable[[], None]) -> dict[str, Any]:
    """Tune the classical controllers of ``task`` on the tuning seeds (cached)."""
    key = f"tune{CACHE_VERSION}/{task}"
    if key in cache:
        return cache[key]
    from tqdm import tqdm

    env_id, kw = env_of(task)
    spec = task_spec(task)
    seeds = range(TUNE_SEED, TUNE_SEED + N_TUNE)
    grid = DUAL_GRID if spec["act_dim"] == 2 else [float(a) for a in CONST_GRID]
    out: dict[str, Any] = {}
    bar = tqdm(total=len(grid) + len(GAIN_GRID) + 3, desc=f"tuning {task}", leave=False)
    sweep, apex = {}, {}
    for a in grid:
        av = np.atleast_1d(np.asarray(a, float))
        pol = ConstantPolicy("c", env_id, kw, av, "")
        outs = run_episodes(pol, seeds)
        label = json.dumps([float(x) for x in av])
        sweep[label] = list(_score(outs, spec["metric"]))
        apex[label] = float(np.nanmean([o.apex_mean for o in outs]))
        bar.update()
    out["constant_sweep"], out["constant_apex"] = sweep, apex
    out["best_constant"] = json.loads(_best(sweep))
    out["apex_constant"] = json.loads(max(apex, key=apex.get))
    if spec["act_dim"] == 1:
        gains = {}
        for g in GAIN_GRID:
            pol = ControllerPolicy("df", env_id, kw, lambda g=g: DelayedFeedback(g, spec["period"]))
            gains[str(g)] = list(_score(run_episodes(pol, seeds), spec["metric"]))
            bar.update()
        out["gain_sweep"] = gains
        out["best_gain"] = float(_best(gains))
        H, U = collect_returns(env_id, TUNE_SEED + 100, 32, amp=0.3, env_kwargs=kw)
        bar.update()
        fits = []
        for m in (1, 2):
            try:
                mdl = fit_return_map(H, U, m=m, radius=0.6)
            except ValueError:
                continue
            pol = ControllerPolicy("ogy", env_id, kw, lambda mdl=mdl: OGYController(mdl, window=0.6))
            fits.append((list(_score(run_episodes(pol, seeds), spec["metric"])), mdl))
            bar.update()
        if fits:
            r, mdl = max(fits, key=lambda x: tuple(x[0]))
            out["ogy_model"] = {"h_star": mdl.h_star, "a": list(mdl.a), "g": mdl.g,
                                "g_prev": mdl.g_prev, "resid": mdl.resid,
                                "n_points": mdl.n_points, "tune_score": r}
    bar.close()
    cache[key] = out
    save()
    return out


class _ConstVec(Constant):
    """A constant action of any dimension."""

    def __init__(self, a: np.ndarray):
        a = np.asarray(a, float)
        if not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1):
            raise ValueError(f"a constant action must lie in [-1, 1], got {a.tolist()}")
        self.a = a.copy()


class _ConstBatch:
    """Constant actions for a batch without per-row Python calls."""

    needs_info = False

    def __init__(self, a: np.ndarray, n: int):
        self.a = np.tile(np.asarray(a, float), (n, 1))

    def reset(self, seeds: Any) -> None:
        pass

    def act_batch(self, obs: Any, infos: Any) -> np.ndarray:
        return self.a.copy()


class ConstantPolicy(Policy):
    """Hold the action ``a`` (a policy: acts from nothing)."""

    def __init__(self, name: str, env_id: str, env_kwargs: dict[str, Any], a: Any,
                 description: str):
        self.name, self.env_id, self.env_kwargs = name, env_id, dict(env_kwargs)
        self.a, self.description = np.atleast_1d(np.asarray(a, float)), description

    def batch(self, n: int) -> _ConstBatch:
        return _ConstBatch(self.a, n)


def _fmt_a(a: Any) -> str:
    v = np.atleast_1d(np.asarray(a, float))
    return "a = " + (f"{v[0]:+.1f}" if v.size == 1 else "(" + ", ".join(f"{x:+.1f}" for x in v) + ")")


# ----------------------------------------------------------------------------------------------
# the controllers of a task
# ----------------------------------------------------------------------------------------------
def _files_hash(paths: list[Path]) -> str:
    h = hashlib.sha1()
    for p in sorted(paths):
        if p.is_file():
            h.update(p.name.encode())
            h.update(p.read_bytes())
    return h.hexdigest()[:12]


def model_folders(models: Path, task: str) -> dict[str, Path]:
    """``name -> folder`` of the trained controllers ``<models>/<name>_<task>``."""
    out = {}
    if not models.is_dir():
        return out
    for d in sorted(models.iterdir()):
        if not d.is_dir() or not d.name.endswith("_" + task):
            continue
        name = d.name[: -len(task) - 1]
        if "_" in name and name.split("_", 1)[1] + "_" + task in TASKS:  # a longer task name
            continue
        if name and ((d / "model.zip").is_file() or (d / "model.json").is_file()):
            out[name] = d
    return out


def controller_for(name: str, task: str, tuned: dict[str, Any], models: Path
                   ) -> tuple[Policy | None, str, str]:
    """``(policy or None, setting or reason, fingerprint)`` of controller ``name`` on ``task``."""
    env_id, kw = env_of(task)
    spec = task_spec(task)
    d1 = spec["act_dim"]
    if name in ONLY_ON and task not in ONLY_ON[name]:
        return None, f"only on {', '.join(ONLY_ON[name])}", ""
    if name in ONE_D and d1 != 1:
        return None, "one action dimension only", ""
    if name == "uncontrolled":
        return ConstantPolicy(name, env_id, kw, np.zeros(d1), "a = 0"), "a = 0", "c0"
    if name == "random":
        return ControllerPolicy(name, env_id, kw, lambda: RandomController(d1)), "U(-1, 1)", "r"
    if name in ("best_constant", "apex_constant"):
        a = tuned[name]
        how = "the most tuning successes" if spec["metric"] == "success" else \
            {"apex_mean": "the highest tuning apex", "episode_return": "the best tuning return"}[
                spec["metric"]]
        if name == "apex_constant":
            how = "the highest tuning apex"
        s = f"{_fmt_a(a)} ({how})"
        return ConstantPolicy(name, env_id, kw, a, s), s, json.dumps(a)
    if name == "delayed_feedback":
        g, k = tuned["best_gain"], spec["period"]
        return (ControllerPolicy(name, env_id, kw, lambda: DelayedFeedback(g, k)),
                f"K = {g:g}, k = {k}", f"{g}/{k}")
    if name == "ogy":
        if "ogy_model" not in tuned:
            return None, "no return-map fit", ""
        m = tuned["ogy_model"]
        mdl = ReturnMap(m["h_star"], tuple(m["a"]), m["g"], m["g_prev"], m["resid"], m["n_points"])
        return (ControllerPolicy(name, env_id, kw, lambda: OGYController(mdl, window=0.6)),
                f"h* = {mdl.h_star:.3f}, m = {mdl.m}, fit RMS {mdl.resid:.2f}", json.dumps(m))
    if name == "ogy_section":
        from .lib.controllers import SectionOGY, section_model

        mdl = section_model(env_id)
        s = (f"LQR on (y, ydot, r, phi) at r max, h* = 2.505, |u| <= 1, "
             f"K = [{', '.join(f'{k:.0f}' for k in mdl.K)}]")
        return ControllerPolicy(name, env_id, kw, lambda: SectionOGY(mdl, window=1.0)), s, s
    if name == "mpc":
        if task not in MPC_TASKS:
            return None, f"only on {', '.join(MPC_TASKS)}", ""
        from .lib.mpc import expert_for

        h, w_pair, cand = MPC_TASKS[task]
        probe = expert_for(env_id, kw, h, cand, w_pair=w_pair)
        target = f", target h = {h:g}" if h is not None else ""
        s = (f"CEM, {cand} candidates x {probe.cfg.iters} iterations, {probe.cfg.horizon} cycles "
             f"ahead{target}")
        return (PlannerPolicy("mpc", env_id, kw,
                              lambda n: expert_for(env_id, kw, h, cand, w_pair=w_pair), s), s, s)
    own, of = model_folders(models, task), MODELS_OF.get(task, task)
    alias = model_folders(models, of) if of != task else {}
    if name == "fvi_lqr":  # the fvi model of the task, handing over to the LQR near the orbit
        if "fvi" not in own and "fvi" not in alias:
            return None, f"no fvi model ({models}/fvi_{of} missing)", ""
        from .lib.lookahead import FVIController

        d = own.get("fvi", alias.get("fvi"))
        base = load_policy(d)
        s = (f"{base.description}; the section LQR where the sensed q < {FVI_HOLD_Q:g} "
             f"(K = [{', '.join(f'{k:.0f}' for k in FVIController.load(d).K)}])")
        return (PlannerPolicy("fvi_lqr", base.env_id, base.env_kwargs,
                              lambda n: FVIController.load(d, hold_q=FVI_HOLD_Q), s),
                s, _files_hash(list(d.iterdir())) + f"/hold{FVI_HOLD_Q:g}")
    if name in own:
        d, (base_env, base_kw) = own[name], env_of(task)
    elif name in alias:
        d, (base_env, base_kw) = alias[name], env_of(of)
    else:
        return None, f"not trained ({models}/{name}_{task} missing)", ""
    try:
        pol = load_policy(d)
    except (OSError, ValueError) as e:
        return None, f"cannot load {d}: {e}", ""
    if pol.env_id != base_env or _canon(pol.env_kwargs) != _canon(base_kw):
        return None, (f"{d} was trained on {pol.env_id} {pol.env_kwargs}, not this task's "
                      f"{base_env} {base_kw}"), ""
    return pol, pol.description, _files_hash(list(d.iterdir()))


def _canon(kw: dict[str, Any]) -> dict[str, Any]:
    """Env kwargs without training-only reward settings (the evaluation uses the task's)."""
    out = json.loads(json.dumps(kw))
    tk = dict(out.get("task_kwargs") or {})
    for k in ("w_light", "offset", "w_target", "target", "sigma_target", "w_ctrl"):
        tk.pop(k, None)
    if tk:
        out["task_kwargs"] = tk
    else:
        out.pop("task_kwargs", None)
    return out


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
        cache = json.loads(path.read_text())
        if not isinstance(cache, dict) or cache.get("version") != CACHE_VERSION:
            raise ValueError(f"version {cache.get('version') if isinstance(cache, dict) else '?'}"
                             f", expected {CACHE_VERSION}")
        return cache
    except (ValueError, OSError) as e:
        bad = path.with_suffix(path.suffix + ".corrupt")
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


def _vals(cell: dict[str, Any], key: str) -> np.ndarray:
    return np.array([np.nan if e[key] is None else float(e[key]) for e in cell["episodes"]])


def summary(cell: dict[str, Any]) -> dict[str, Any]:
    """Rates with Wilson intervals, means with bootstrap intervals."""
    eps = cell["episodes"]
    n = len(eps)
    s: dict[str, Any] = {"n": n}
    if eps and eps[0]["success"] is not None:
        k = sum(bool(e["success"]) for e in eps)
        s["success"] = wilson_ci(k, n)
        s["on_target"] = mean_ci(_vals(cell, "on_target"))[:3]
        if eps[0]["holds"] is not None:
            s["holds"] = wilson_ci(sum(bool(e["holds"]) for e in eps), n)
    for key in ("apex_mean", "episode_return", "control_effort", "stabilised_at"):
        s[key] = mean_ci(_vals(cell, key))[:3]
    return s


def compare(a: dict[str, Any], b: dict[str, Any], metric: str) -> dict[str, Any]:
    """Paired comparison of cell ``a`` against ``b`` on their common seeds."""
    sa = {e["seed"]: e for e in a["episodes"]}
    common = [e["seed"] for e in b["episodes"] if e["seed"] in sa]
    ea = [sa[s] for s in common]
    eb = [e for e in b["episodes"] if e["seed"] in sa]
    if metric == "success":
        m = mcnemar([bool(e["success"]) for e in ea], [bool(e["success"]) for e in eb])
        verdict = "better" if m.a_better else "worse" if m.b_better else "no difference"
        return {"test": "mcnemar", "a_only": m.a_only, "b_only": m.b_only, "p": m.p,
                "verdict": verdict, "n": len(common)}
    x = [np.nan if e[metric] is None else e[metric] for e in ea]
    y = [np.nan if e[metric] is None else e[metric] for e in eb]
    d = paired_bootstrap(x, y)
    verdict = "better" if d.a_better else "worse" if d.b_better else "no difference"
    base = float(np.nanmean(y)) if len(y) else math.nan
    return {"test": "paired bootstrap", "mean": d.mean, "low": d.low, "high": d.high, "p": d.p,
            "verdict": verdict, "n": d.n, "rel": d.mean / base if base else math.nan}


# ----------------------------------------------------------------------------------------------
# report
# ----------------------------------------------------------------------------------------------
def _pct(v: tuple[float, float, float]) -> str:
    return "-" if not math.isfinite(v[0]) else f"{100 * v[0]:.0f} % [{100 * v[1]:.0f}, {100 * v[2]:.0f}]"


def _num(v: tuple[float, float, float], nd: int = 2) -> str:
    return "-" if not math.isfinite(v[0]) else f"{v[0]:.{nd}f} [{v[1]:.{nd}f}, {v[2]:.{nd}f}]"


def _p(p: float) -> str:
    """A p-value; 0 from 10,000 bootstrap resamples is ``< 1e-4``."""
    return "p < 1e-4" if p < 1e-4 else f"p = {p:.2g}"


def _cmp_text(c: dict[str, Any] | None) -> str:
    if c is None:
        return "-"
    if c["test"] == "mcnemar":
        return f"{c['verdict']} ({c['a_only']}:{c['b_only']}, {_p(c['p'])})"
    return (f"{c['verdict']} ({c['mean']:+.2f} [{c['low']:+.2f}, {c['high']:+.2f}], "
            f"{_p(c['p'])})")


def _primary(s: dict[str, Any], metric: str) -> str:
    if metric == "success":
        return _pct(s["success"]) if "success" in s else "-"
    return _num(s[metric], 2 if metric == "apex_mean" else 1)


def write_outputs(res: dict[str, Any], out: Path, command: str, n_seeds: int, n_planner: int,
                  conditions: list[str], wall: float) -> None:
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for task, tr in res["tasks"].items():
        for name, cr in tr["controllers"].items():
            for cond, cell in cr.get("cells", {}).items():
                s = summary(cell)
                r = {"task": task, "controller": name, "league": cr["league"], "condition": cond,
                     "n_seeds": s["n"], "setting": cr["setting"], "wall_s": round(cell["wall_s"], 2)}
                for k in ("success", "on_target", "holds", "apex_mean", "episode_return",
                          "control_effort", "stabilised_at"):
                    if k in s:
                        r[k], r[k + "_lo"], r[k + "_hi"] = (round(float(x), 5) for x in s[k])
                c = cr.get("vs_best_constant", {}).get(cond)
                if c:
                    r["vs_best_constant"] = c["verdict"]
                    r["vs_p"] = round(c["p"], 5)
                rows.append(r)
    fields = ["task", "controller", "league", "condition", "n_seeds", "setting", "wall_s"]
    for k in ("success", "on_target", "holds", "apex_mean", "episode_return", "control_effort",
              "stabilised_at"):
        fields += [k, k + "_lo", k + "_hi"]
    fields += ["vs_best_constant", "vs_p"]
    with open(out / "benchmark.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    figs = plots(res, out / "figures")
    cell_s = sum(cell["wall_s"] for tr in res["tasks"].values()
                 for cr in tr["controllers"].values() for cell in cr.get("cells", {}).values())
    L = ["# Chaos-control benchmark", "",
         f"Generated by `{command}`: {cell_s / 60:.0f} min of wall time for its cells when they "
         f"ran (this invocation took {wall / 60:.1f} min, the rest came from its cache) on the "
         f"2-core machine, shared with other jobs. `benchmark.csv` (beside this file) has every cell and "
         f"condition with the interval ends and each cell's wall time.", "",
         "**Protocol.** One episode per evaluation seed and controller: "
         f"{n_seeds} seeds ({EVAL_SEED} .. {EVAL_SEED + n_seeds - 1}) for every controller except "
         f"the sampling planner `mpc` ({n_planner} seeds, the first of the same list, and its "
         "comparisons are on those). Episodes run batched on the vector env; a test "
         "(`tests/test_benchmark.py`) checks that the outcome of every kind of controller equals "
         "one `gymnasium.make` env per seed, seed by seed. Columns: *success*, the task's "
         "`is_success` at the episode's last step (Wilson 95 % interval); *on target*, the "
         "fraction of the second half's decisions with `is_success`; *holds*, success and "
         "`is_success` at every decision of 240 beats after the time limit; mean apex height, "
         "return and effort (mean a^2) with bootstrap 95 % intervals. *vs best constant*: a "
         "paired test on the same seeds, McNemar (pairs where only this controller succeeded : "
         "only the constant did, exact p) on success, a paired bootstrap (mean difference, 95 % "
         "interval, p) of the apex height (height tasks) or the return (chaotic); a controller "
         "is *better* only at p < 0.05. Robustness columns: the primary metric on the same "
         "seeds with observation noise of 1e-4 and 1e-3 observation scales (`obs_noise`), the "
         "cis fraction not observed (`observe_phi=False`) and a plant drawn within +-2 % of "
         "the nominal parameters (`param_jitter=0.02`). Planners plan on the nominal model from "
         "the sensed state; without phi they predict it with their model. Tuning of the "
         f"classical controllers uses seeds {TUNE_SEED} .. {TUNE_SEED + N_TUNE - 1}.", ""]
    L += goals(res)
    for task, tr in res["tasks"].items():
        env_id, kw = env_of(task)
        spec = task_spec(task)
        metric = spec["metric"]
        desc = f"`{env_id}`" + (f" with `{json.dumps(kw)}`" if kw else "")
        L += [f"## {task} ({desc})", ""]
        label = {"success": "success", "apex_mean": "mean apex", "episode_return": "return"}[metric]
        rob = [c for c in conditions if c != "nominal"]
        for league, title in (("policy", "Policies (act from observations)"),
                              ("planner", "Planners (read or simulate the simulator; upper bounds)")):
            names = [n for n, cr in tr["controllers"].items() if cr["league"] == league]
            if not names:
                continue
            L += [f"**{title}**", "",
                  "| controller | setting | seeds | success | on target | holds 240 beats | mean apex "
                  "| return | effort | vs best constant | "
                  + " | ".join(f"{label}: {CONDITION_LABELS[c]}" for c in rob) + " |",
                  "|" + "---|" * (10 + len(rob))]
            for name in names:
                cr = tr["controllers"][name]
                cell = cr.get("cells", {}).get("nominal")
                if cell is None:
                    L.append(f"| {name} | {cr['setting']} | - |" + " - |" * (7 + len(rob)))
                    continue
                s = summary(cell)
                robs = []
                for c in rob:
                    rc = cr.get("cells", {}).get(c)
                    robs.append(_primary(summary(rc), metric) if rc else "-")
                L.append(
                    f"| {name} | {cr['setting']} | {s['n']} | "
                    f"{_pct(s['success']) if 'success' in s else 'n/a'} | "
                    f"{_num(s['on_target']) if 'on_target' in s else 'n/a'} | "
                    f"{_pct(s['holds']) if 'holds' in s else 'n/a'} | {_num(s['apex_mean'])} | "
                    f"{_num(s['episode_return'], 1)} | {_num(s['control_effort'], 3)} | "
                    f"{_cmp_text(cr.get('vs_best_constant', {}).get('nominal'))} | "
                    + " | ".join(robs) + " |")
            L.append("")
        t = tr.get("tuned", {})
        if t:
            what = label if metric != "success" else "success rate"
            sw = ", ".join(f"{_fmt_a(json.loads(a))[4:]}: {v[0]:.3g} / {v[1]:.1f}"
                           for a, v in t["constant_sweep"].items())
            L += [f"Constant sweep on the tuning seeds ({what} / mean return): {sw}."]
            if "gain_sweep" in t:
                L += [f"Delayed-feedback gain sweep ({what} / mean return): " + ", ".join(
                    f"{float(g):g}: {v[0]:.3g} / {v[1]:.1f}" for g, v in t["gain_sweep"].items()) + "."]
            if "ogy_model" in t:
                m = t["ogy_model"]
                L += [f"OGY return-map fit: h* = {m['h_star']:.3f}, a = {[round(x, 3) for x in m['a']]}, "
                      f"g = {m['g']:.3f}, RMS residual {m['resid']:.3f} on {m['n_points']} points."]
            L.append("")
    L += timing_lines(res, n_seeds)
    notes = Path(__file__).with_name("benchmark_notes.md")
    if notes.is_file():
        L += [notes.read_text().rstrip(), ""]
    L += ["## Figures", ""] + [f"![{f}](figures/{f})" for f in figs] + [""]
    (out / "benchmark.md").write_text("\n".join(L))


def timing_lines(res: dict[str, Any], n_seeds: int) -> list[str]:
    per: dict[str, list[float]] = {}
    for tr in res["tasks"].values():
        for name, cr in tr["controllers"].items():
            for cell in cr.get("cells", {}).values():
                k = len(cell["episodes"])
                if k:
                    per.setdefault(name, []).append(cell["wall_s"] / k)
    if not per:
        return []
    L = ["## Cost", "", "Wall seconds per episode (with the 240-beat extension on the periodic "
         "tasks), median over the cells of each controller; a cell's time grows linearly with "
         "its seeds (all seeds of a cell run at once, so its fixed cost is shared).", "",
         "| controller | s per episode | cells |", "|---|---|---|"]
    for name, v in sorted(per.items(), key=lambda x: np.median(x[1])):
        L.append(f"| {name} | {np.median(v):.4f} | {len(v)} |")
    return L + [""]


GOALS = (("period 1 from the chaos", ("periodic", "period1_cycle", "coating", "dual")),
         ("period 2", ("period2", "period2_cycle")),
         ("height", ("height", "height_cycle")),
         ("chaotic", ("chaotic",)))


def goals(res: dict[str, Any]) -> list[str]:
    """The issue's goals for policies, read off the cells (best policy per goal)."""
    L = ["## Goals for policies (no simulator at run time)", ""]
    for goal, tasks in GOALS:
        best = None
        for task in tasks:
            tr = res["tasks"].get(task)
            if tr is None:
                continue
            metric = task_spec(task)["metric"]
            for name, cr in tr["controllers"].items():
                if cr["league"] != "policy" or name in ("best_constant", "apex_constant") or \
                        "nominal" not in cr.get("cells", {}):
                    continue
                s = summary(cr["cells"]["nominal"])
                v = s["success"][0] if metric == "success" else s[metric][0]
                c = cr.get("vs_best_constant", {}).get("nominal")
                if best is None or v > best[0]:
                    best = (v, task, name, s, c, cr)
        if best is None:
            L.append(f"- **{goal}**: no policy evaluated.")
            continue
        v, task, name, s, c, cr = best
        metric = task_spec(task)["metric"]
        if goal == "period 1 from the chaos":
            n4 = cr["cells"].get("noise_1e-4")
            r4 = summary(n4)["success"][0] if n4 else math.nan
            ok = v >= 0.9 and r4 >= 0.8
            txt = (f"best policy `{name}` on `{task}`: {_pct(s['success'])}, under noise 1e-4 "
                   f"{'-' if not math.isfinite(r4) else f'{100 * r4:.0f} %'} (goal: 90 % and 80 %)")
        elif goal == "period 2":
            ok = v >= 0.9 and bool(c) and c["verdict"] == "better"
            txt = (f"best policy `{name}` on `{task}`: {_pct(s['success'])}, vs best constant "
                   f"{_cmp_text(c)} (goal: 90 %, significantly better)")
        elif goal == "height":
            ok = bool(c) and c["verdict"] == "better" and c["low"] > 0 and c.get("rel", 0) >= 0.10
            txt = (f"best policy `{name}` on `{task}`: mean apex {_num(s['apex_mean'])}, vs best "
                   f"constant {_cmp_text(c)}, {100 * (c or {}).get('rel', math.nan):+.1f} % "
                   f"(goal: significantly better by at least 10 %)")
        else:
            ok = bool(c) and c["verdict"] == "better"
            txt = (f"best policy `{name}` on `{task}`: return {_num(s['episode_return'], 1)}, vs "
                   f"best constant {_cmp_text(c)} (goal: significantly better)")
        L.append(f"- **{goal}**: {'reached' if ok else 'not reached'}; {txt}.")
    for task in ("hold", "capture"):
        tr = res["tasks"].get(task)
        if tr is None:
            continue
        parts = []
        for name, cr in tr["controllers"].items():
            cell = cr.get("cells", {}).get("nominal")
            if cell is not None and name not in ("uncontrolled", "random"):
                parts.append(f"`{name}` ({cr['league']}) {_pct(summary(cell)['success'])}")
        L.append(f"- graded step **{task}** (starts within {1e-3 if task == 'hold' else 1e-2:g} "
                 f"of the h = 2.505 orbit): " + ", ".join(parts) + ".")
    return L + [""]


def plots(res: dict[str, Any], out: Path) -> list[str]:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    out.mkdir(parents=True, exist_ok=True)
    tasks = list(res["tasks"])
    fig, axes = plt.subplots(len(tasks), 1, figsize=(9, 2.3 * len(tasks)), squeeze=False)
    for ax, task in zip(axes[:, 0], tasks):
        metric = task_spec(task)["metric"]
        names, vals, lo, hi, col = [], [], [], [], []
        for name, cr in res["tasks"][task]["controllers"].items():
            cell = cr.get("cells", {}).get("nominal")
            if cell is None:
                continue
            s = summary(cell)
            v = s["success"] if metric == "success" else s[metric]
            names.append(name)
            vals.append(v[0])
            lo.append(max(0.0, v[0] - v[1]) if math.isfinite(v[1]) else 0.0)
            hi.append(max(0.0, v[2] - v[0]) if math.isfinite(v[2]) else 0.0)
            col.append("tab:blue" if cr["league"] == "policy" else "tab:orange")
        x = np.arange(len(names))
        ax.bar(x, vals, yerr=[lo, hi], color=col, capsize=3)
        ax.set_xticks(x, names, rotation=20, fontsize=8)
        ax.set_ylabel({"success": "success", "apex_mean": "mean apex", "episode_return": "return"}[metric])
        if metric == "success":
            ax.set_ylim(0, 1.05)
        ax.set_title(f"{task} (blue: policies, orange: planners; 95 % intervals)", fontsize=9)
    fig.tight_layout()
    name = "benchmark_overview.png"
    fig.savefig(out / name, dpi=90)
    plt.close(fig)
    return [name]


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
    ap.add_argument("--models", default="agents/models")
    ap.add_argument("--out", default="docs")
    ap.add_argument("--cache", default="runs/benchmark_cache.json")
    ap.add_argument("--fresh", action="store_true", help="ignore the cache")
    ap.add_argument("--ray", metavar="ADDRESS", default=None,
                    help="run the cells as Ray tasks on the cluster at ADDRESS ('local': a Ray "
                         "started for this run; default $LCE_RAY_ADDRESS, else here); the same "
                         "outcomes, episode by episode (needs pip install -e '.[ray]')")
    ap.add_argument("--scaling", action="store_true",
                    help="only print how a cell's wall time grows with its seeds, and exit")
    args = ap.parse_args(argv)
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
    import lce_jump_env  # noqa: F401 - registers the env ids
    from tqdm import tqdm

    models = Path(args.models)
    cache_p = Path(args.cache)
    cache_p.parent.mkdir(parents=True, exist_ok=True)
    cache = load_cache(cache_p, args.fresh)
    cache["version"] = CACHE_VERSION

    def save() -> None:
        tmp = cache_p.with_suffix(".tmp")
        tmp.write_text(json.dumps(cache))
        os.replace(tmp, cache_p)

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
                        continue
                    sd = pseeds if name == "mpc" else seeds
                    for cond in args.conditions:
                        if league == "planner" and cond != "nominal" \
                                and task not in PLANNER_ROBUSTNESS:
                            continue  # the planners' robustness (their CPU cost): main task only
                        key = f"v{CACHE_VERSION}/{task}/{name}/{cond}/{fp}"
                        if task_spec(task)["metric"] == "success":
                            key += "/beating"  # success needs a beating balloon (agents.episodes)
                        cell = cache.get(key)
                        if cell is not None and not _valid_cell(cell, sd):
                            print(f"benchmark: cached cell {key} does not match these seeds or "
                                  f"is malformed; recomputing", file=sys.stderr)
                            cell = None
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
    write_outputs(res, out, cmd, args.seeds, args.planner_seeds, args.conditions, wall)
    print(f"benchmark: wrote {out / 'benchmark.md'} and {out / 'benchmark.csv'} "
          f"({wall:.0f} s)")
    for line in goals(res)[2:-1]:
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
