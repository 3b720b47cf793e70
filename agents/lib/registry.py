"""The benchmark's tasks, robustness conditions and controllers (``python -m agents.benchmark``).

**The controller registry is** :func:`controller_for`: the one place where a controller name
(``uncontrolled``, ``best_constant``, ``ogy_section``, ``mpc``, ``fvi_lqr``, a model folder
``<models>/<name>_<task>``, ...) maps to the policy that runs it, its setting (the table's
text) and its fingerprint (part of the cache key: a changed controller is re-evaluated). To add
a controller: add its name to :data:`CLASSICAL` (acts from the observation) or
:data:`PLANNERS` (reads or simulates the simulator) so that it runs by default, restrict it
with :data:`ONLY_ON` / :data:`ONE_D` if it applies to some tasks only, and give it a branch in
:func:`controller_for` that returns ``(policy, setting, fingerprint)`` (or
``(None, reason, "")`` where it does not apply). A trained model needs no code: a folder
``lce_jump_env/models/<name>_<task>`` is found by :func:`model_folders`.

The classical controllers are tuned here too (:func:`tune`: the constant sweep, the feedback
gain, the OGY fit, on the tuning seeds).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Callable

import numpy as np

from lce_jump_env.control.controllers import (
    Constant,
    DelayedFeedback,
    OGYController,
    RandomController,
    ReturnMap,
    collect_returns,
    fit_return_map,
)
from lce_jump_env.control.policies import ControllerPolicy, PlannerPolicy, Policy, load_policy

from .episodes import run_episodes

EVAL_SEED = 20_000
TUNE_SEED = 900
N_TUNE = 32
#: 4: the honest sensor (every measured channel noised), the plants that beat
CACHE_VERSION = 4

#: benchmark task -> (env id, env kwargs over its registration)
TASKS: dict[str, tuple[str, dict[str, Any]]] = {
    "periodic": ("LCEBalloonJump-v0", {}),
    "period1_cycle": ("LCEBalloonJumpCycle-v0", {}),
    "coating": ("LCEBalloonJumpCoating-v0", {}),
    "dual": ("LCEBalloonJumpDual-v0", {}),
    "period2": ("LCEBalloonJumpPeriod2-v0", {}),
    "period2_cycle": ("LCEBalloonJumpPeriod2Cycle-v0", {}),
    "height": ("LCEBalloonJumpHeight-v0", {}),
    "height_cycle": ("LCEBalloonJumpHeightCycle-v0", {}),
    "chaotic": ("LCEBalloonJumpChaotic-v0", {}),
    "target_height": ("LCEBalloonJumpTargetHeight-v0", {}),
    "hold": ("LCEBalloonJumpHold-v0", {}),
    "capture": ("LCEBalloonJumpCapture-v0", {}),
    # the same with one decision per apex of a jump instead of per maximum of r
    "period1_apex": ("LCEBalloonJumpApex-v0", {}),
    "hold_apex": ("LCEBalloonJumpApexHold-v0", {}),
    "capture_apex": ("LCEBalloonJumpApexCapture-v0", {}),
    "height_apex": ("LCEBalloonJumpHeightApex-v0", {}),
}
#: tasks that evaluate the controllers trained for another (same env, other starts)
MODELS_OF = {"hold": "period1_cycle", "capture": "period1_cycle",
             "hold_apex": "period1_apex", "capture_apex": "period1_apex"}
TASK_ENVS = {t: e for t, (e, _) in TASKS.items()}
DEFAULT_TASKS = tuple(TASKS)
#: robustness conditions: env options over the task's env. The noise is on every channel a
#: sensor measures (the state and the apex heights); the plants of ``param_jitter`` beat
#: (a plant that cannot is drawn again); ``drift`` moves the lamp's intensity and the
#: substrate's stiffness by up to 2 % over the episode; ``combined`` is the three at once
CONDITIONS: dict[str, dict[str, Any]] = {
    "nominal": {}, "noise_1e-4": {"obs_noise": 1e-4}, "noise_1e-3": {"obs_noise": 1e-3},
    "no_phi": {"observe_phi": False}, "mismatch": {"param_jitter": 0.02},
    "mismatch_5": {"param_jitter": 0.05}, "drift": {"drift": 0.02},
    "combined": {"obs_noise": 1e-3, "observe_phi": False, "param_jitter": 0.02}}
CONDITION_LABELS = {"nominal": "nominal", "noise_1e-4": "noise 1e-4", "noise_1e-3": "noise 1e-3",
                    "no_phi": "phi unobserved", "mismatch": "+-2 % plant",
                    "mismatch_5": "+-5 % plant", "drift": "2 % drift",
                    "combined": "noise 1e-3, no phi, +-2 % plant"}
CLASSICAL = ("uncontrolled", "random", "best_constant", "apex_constant", "delayed_feedback", "ogy",
             "ogy_section")
PLANNERS = ("fvi", "fvi_lqr", "mpc", "tree")
#: ``fvi_lqr``: ``fvi`` that hands over to the section LQR where the sensed state's scaled
#: cost-to-go ``q`` is below this (``q < 1``: the LQR's action lies inside the band)
FVI_HOLD_Q = 1.0
CONTROLLERS = CLASSICAL + ("ppo", "sac", "fqi", "table") + PLANNERS
#: the sampling planner per task: (apex height it targets, weight of repeating returns, candidates)
#: (on the cycle variants only: about 27 s of CPU per episode with the 240-beat extension)
MPC_TASKS: dict[str, tuple[float | None, float, int]] = {
    "period1_cycle": (2.505, 1.0, 128), "period2_cycle": (None, 1.0, 64),
    "height_cycle": (None, 0.0, 64)}
#: the tasks where the planners also run the robustness conditions (their CPU cost): period 1
#: from the chaos, at r max and at the apex
PLANNER_ROBUSTNESS = ("period1_cycle", "period1_apex")
ONLY_ON = {"apex_constant": ("height", "height_cycle", "height_apex"),
           "ogy_section": ("period1_cycle", "hold", "capture", "period1_apex", "hold_apex",
                           "capture_apex"),
           "tree": ("height_cycle",)}
ONE_D = ("delayed_feedback", "ogy", "ogy_section", "mpc", "tree")
#: the tree search's settings (:class:`lce_jump_env.control.tree.TreeConfig`): bang-bang, 8 beats ahead (256
#: sequences; depth 6 jumps +17 % over the best constant, depth 8 far more: the gain is not
#: monotone in the depth, as high jumps are prepared over several beats)
TREE_DEPTH, TREE_LEVELS = 8, (-1.0, 1.0)  # controllers of one action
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

    from lce_jump_env.envs.tasks import make_task

    env_id, kw = env_of(task)
    full = {**(gym.spec(env_id).kwargs or {}), **kw}
    t = make_task(full.get("task", "periodic"), full.get("task_kwargs"))
    metric = {"height": "apex_mean", "chaotic": "episode_return"}.get(t.name, "success")
    return {"kind": t.name, "period": int(getattr(t, "period", 1)), "metric": metric,
            "act_dim": 2 if full.get("control") == "both" else 1,
            "cycle": full.get("decision", "fixed") in ("cycle", "apex")}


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


def fmt_action(a: Any) -> str:
    """``a = +0.5`` or ``a = (+0.5, -1.0)``."""
    v = np.atleast_1d(np.asarray(a, float))
    return "a = " + (f"{v[0]:+.1f}" if v.size == 1 else "(" + ", ".join(f"{x:+.1f}" for x in v) + ")")


# ----------------------------------------------------------------------------------------------
# the controllers of a task
# ----------------------------------------------------------------------------------------------
def _files_hash(paths: list[Path]) -> str:
    """The fingerprint of a model folder's files: what the controller is built from (its model
    card, ``README.md``, is written from the benchmark's results and is not part of it)."""
    h = hashlib.sha1()
    for p in sorted(paths):
        if p.is_file() and p.name != "README.md":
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


#: how the reason of a model folder that does not load begins (the benchmark reports it and
#: goes on without that controller)
CANNOT_LOAD = "cannot load"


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
        s = f"{fmt_action(a)} ({how})"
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
        from lce_jump_env.control.controllers import SectionOGY, section_model

        mdl = section_model(env_id, env_kwargs=kw)
        where = ("(y, r, rdot, phi) at each apex" if tuple(mdl.cols) == (0, 2, 3, 4)
                 else "(y, ydot, r, phi) at r max")
        s = (f"LQR on {where}, h* = 2.505, |u| <= 1, "
             f"K = [{', '.join(f'{k:.0f}' for k in mdl.K)}]")
        return ControllerPolicy(name, env_id, kw, lambda: SectionOGY(mdl, window=1.0)), s, s
    if name == "mpc":
        if task not in MPC_TASKS:
            return None, f"only on {', '.join(MPC_TASKS)}", ""
        from lce_jump_env.control.mpc import expert_for

        h, w_pair, cand = MPC_TASKS[task]
        probe = expert_for(env_id, kw, h, cand, w_pair=w_pair)
        target = f", target h = {h:g}" if h is not None else ""
        s = (f"CEM, {cand} candidates x {probe.cfg.iters} iterations, {probe.cfg.horizon} cycles "
             f"ahead{target}")
        return (PlannerPolicy("mpc", env_id, kw,
                              lambda n: expert_for(env_id, kw, h, cand, w_pair=w_pair), s), s, s)
    if name == "tree":
        from lce_jump_env.control.tree import TreeConfig, TreeSearchController

        cfg = TreeConfig(depth=TREE_DEPTH, levels=TREE_LEVELS)
        s = (f"every sequence of a in {{{', '.join(f'{a:+g}' for a in cfg.levels)}}} over "
             f"{cfg.depth} beats ({len(cfg.sequences)}) on the simulator, each apex paying "
             f"h - {cfg.offset:g}")
        return (PlannerPolicy("tree", env_id, kw, lambda n: TreeSearchController(cfg), s), s, s)
    own, of = model_folders(models, task), MODELS_OF.get(task, task)
    alias = model_folders(models, of) if of != task else {}
    if name == "fvi_lqr":  # the fvi model of the task, handing over to the LQR near the orbit
        if "fvi" not in own and "fvi" not in alias:
            return None, f"no fvi model ({models}/fvi_{of} missing)", ""
        from lce_jump_env.control.lookahead import FVIController

        d = own.get("fvi", alias.get("fvi"))
        try:
            base = load_policy(d)
            fv = FVIController.load(d)
        except (OSError, ValueError) as e:  # a bad folder is reported and skipped
            return None, f"{CANNOT_LOAD} {d}: {' '.join(str(e).split())}", ""
        if fv.K.ndim == 1:
            s = (f"{base.description}; the section LQR where the sensed q < {FVI_HOLD_Q:g} "
                 f"(K = [{', '.join(f'{k:.0f}' for k in fv.K)}])")
        else:  # a stable orbit held by a constant
            s = (f"{base.description}; the constant a = {fv.hold_action:g} where the sensed "
                 f"q < {FVI_HOLD_Q:g} (a stable period-{len(fv.K)} orbit)")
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
    except (OSError, ValueError) as e:  # a bad folder is reported and skipped
        return None, f"{CANNOT_LOAD} {d}: {' '.join(str(e).split())}", ""
    if (pol.env_id != base_env
            or evaluation_kwargs(pol.env_kwargs) != evaluation_kwargs(base_kw)):
        return None, (f"{d} was trained on {pol.env_id} {pol.env_kwargs}, not this task's "
                      f"{base_env} {base_kw}"), ""
    return pol, pol.description, _files_hash(list(d.iterdir()))


def evaluation_kwargs(kw: dict[str, Any]) -> dict[str, Any]:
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
