"""The benchmark's cases, robustness conditions and controllers (``python -m agents.benchmark``).

A **case** is what the benchmark evaluates on: an env id with its kwargs (:data:`CASES`; the
reward it pays is the env's task, :mod:`lce_jump_env.envs.tasks`), run under each robustness
condition of :data:`CONDITIONS`. A cell is one controller on one case under one condition.

**The controller registry is** :data:`CONTROLLER_BUILDERS`: controller name -> its entry (its
league, the builder that makes it for a case, the cases it runs on). :func:`controller_for`
looks a name up there and returns the policy that runs it, its setting (the table's text) and
its fingerprint (part of the cache key: a changed controller is re-evaluated). To add a
controller: add an entry (a builder returns ``(policy, setting, fingerprint)``, or
``(None, reason, "")`` where it does not apply); every entry runs by default. A trained model
needs no code: a folder ``lce_jump_env/models/<name>_<case>`` is found by
:func:`model_folders` and built by :data:`TRAINED`.

The classical controllers are tuned here too (:func:`tune`: the constant sweep, the feedback
gain, the OGY fit, on the tuning seeds).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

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

#: benchmark case -> (env id, env kwargs over its registration)
CASES: dict[str, tuple[str, dict[str, Any]]] = {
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
#: cases that evaluate the controllers trained for another (same env, other starts)
MODELS_OF = {"hold": "period1_cycle", "capture": "period1_cycle",
             "hold_apex": "period1_apex", "capture_apex": "period1_apex"}
DEFAULT_CASES = tuple(CASES)
#: robustness conditions: env options over the case's env. The noise is on every channel a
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
#: ``fvi_lqr``: ``fvi`` that hands over to the section LQR where the sensed state's scaled
#: cost-to-go ``q`` is below this (``q < 1``: the LQR's action lies inside the band)
FVI_HOLD_Q = 1.0
#: the sampling planner per case: (apex height it targets, weight of repeating returns, candidates)
#: (on the cycle variants only; its cost per episode: ``python -m agents.planner_cost``)
MPC_CASES: dict[str, tuple[float | None, float, int]] = {
    "period1_cycle": (2.505, 1.0, 128), "period2_cycle": (None, 1.0, 64),
    "height_cycle": (None, 0.0, 64)}
#: the sampling planner's light search (:class:`lce_jump_env.control.mpc.MPCConfig`): where the
#: shifted last plan is known, one iteration of this many candidates first, kept where it pays
#: within ``light_margin`` of what the last plan was predicted to pay; the full search elsewhere.
#: Chosen on period1_cycle's selection seeds 50000 .. 50007 (margin 3): 16 light candidates
#: 8 of 8 successes, 6 of 8 held, 20 sequences simulated per decision; 32: 7 of 8, 7 of 8, 35
#: per decision; a margin of 1 (16 candidates) kept 41 % of the plans light, 244 per decision
#: (the full search: 384)
MPC_LIGHT: dict[str, Any] = {"light_candidates": 16, "light_margin": 3.0}
#: the cases where the planners also run the robustness conditions (their CPU cost): period 1
#: from the chaos, at r max and at the apex
PLANNER_ROBUSTNESS = ("period1_cycle", "period1_apex")
#: the tree search's settings (:class:`lce_jump_env.control.tree.TreeConfig`): bang-bang, 8 beats ahead (256
#: sequences; depth 6 jumps +17 % over the best constant, depth 8 far more: the gain is not
#: monotone in the depth, as high jumps are prepared over several beats)
TREE_DEPTH, TREE_LEVELS = 8, (-1.0, 1.0)  # controllers of one action
CONST_GRID = np.round(np.linspace(-1, 1, 11), 3)
DUAL_GRID = [(a, b) for a in (-1.0, -0.5, 0.0, 0.5, 1.0) for b in (-1.0, -0.5, 0.0, 0.5, 1.0)]
GAIN_GRID = (-2.0, -1.0, -0.5, -0.2, 0.2, 0.5, 1.0, 2.0)


def env_of(case: str) -> tuple[str, dict[str, Any]]:
    """``(env_id, env_kwargs)`` of a benchmark case."""
    if case not in CASES:
        raise ValueError(f"unknown case {case!r}; expected one of {sorted(CASES)}")
    env_id, kw = CASES[case]
    return env_id, json.loads(json.dumps(kw))


def case_spec(case: str) -> dict[str, Any]:
    """The case's reward task (``kind``), period, primary metric, action dimension and whether
    it decides once per cycle."""
    import gymnasium as gym

    from lce_jump_env.envs.tasks import make_task

    env_id, kw = env_of(case)
    full = {**(gym.spec(env_id).kwargs or {}), **kw}
    t = make_task(full.get("task", "periodic"), full.get("task_kwargs"))
    metric = {"height": "apex_mean", "chaotic": "episode_return"}.get(t.name, "success")
    return {"kind": t.name, "period": int(getattr(t, "period", 1)), "metric": metric,
            "act_dim": 2 if full.get("control") == "both" else 1,
            "cycle": full.get("decision", "fixed") in ("cycle", "apex")}


# ----------------------------------------------------------------------------------------------
# tuning the classical controllers
# ----------------------------------------------------------------------------------------------
def tune_key(case: str) -> str:
    """The cache key of the tuned values of ``case``."""
    return f"tune{CACHE_VERSION}/{case}"


def _score(outs: list, metric: str) -> tuple[float, float]:
    """``(primary metric, mean return)`` of tuning episodes: the best is the largest pair
    (on the success cases, the most successes and, among equals, the best return)."""
    ret = float(np.mean([o.episode_return for o in outs]))
    if metric == "success":
        return float(np.mean([bool(o.success) for o in outs])), ret
    return float(np.nanmean([getattr(o, metric) for o in outs])), ret


def _best(sweep: dict[str, list[float]]) -> str:
    return max(sweep, key=lambda k: tuple(sweep[k]))


def tune(case: str, cache: dict[str, Any], save: Callable[[], None]) -> dict[str, Any]:
    """Tune the classical controllers of ``case`` on the tuning seeds (cached)."""
    key = tune_key(case)
    if key in cache:
        return cache[key]
    from tqdm import tqdm

    env_id, kw = env_of(case)
    spec = case_spec(case)
    seeds = range(TUNE_SEED, TUNE_SEED + N_TUNE)
    grid = DUAL_GRID if spec["act_dim"] == 2 else [float(a) for a in CONST_GRID]
    out: dict[str, Any] = {}
    bar = tqdm(total=len(grid) + len(GAIN_GRID) + 3, desc=f"tuning {case}", leave=False)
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
# the controllers of a case
# ----------------------------------------------------------------------------------------------
#: what a builder returns: ``(policy or None, setting or the reason it does not apply, fingerprint)``
Built = tuple[Policy | None, str, str]
T = TypeVar("T")

#: how the reason of a model folder that does not load begins (the benchmark reports it and
#: goes on without that controller)
CANNOT_LOAD = "cannot load"


@dataclass(frozen=True)
class BuildContext:
    """What a builder is given: the controller's name, the case, its env and
    :func:`case_spec`, the case's tuned values (:func:`tune`) and the folder of trained models."""

    name: str
    case: str
    env_id: str
    env_kwargs: dict[str, Any]
    spec: dict[str, Any]
    tuned: dict[str, Any]
    models: Path


@dataclass(frozen=True)
class ControllerEntry:
    """A controller of the registry.

    Attributes
    ----------
    league : str
        ``"policy"`` (acts from the observation) or ``"planner"`` (reads or simulates the
        simulator); a model folder whose policy needs the simulator is a planner whatever its
        entry says.
    build : callable
        ``BuildContext -> (policy or None, setting or reason, fingerprint)``.
    only_on : tuple of str
        The cases it runs on (empty: every case).
    one_d : bool
        Whether it needs a case of one action dimension.
    """

    league: str
    build: Callable[[BuildContext], Built]
    only_on: tuple[str, ...] = ()
    one_d: bool = False

    def __post_init__(self) -> None:
        if self.league not in ("policy", "planner"):
            raise ValueError(f"league {self.league!r}: expected 'policy' or 'planner'")
        unknown = [c for c in self.only_on if c not in CASES]
        if unknown:
            raise ValueError(f"only_on names unknown cases {unknown}; expected some of "
                             f"{sorted(CASES)}")


class _Unloadable(Exception):
    """A model folder that does not load (its message: the reason the benchmark reports)."""


def _read(d: Path, load: Callable[[Path], T]) -> T:
    """``load(d)``; a folder that does not load raises :class:`_Unloadable`, which
    :func:`controller_for` turns into the reason to skip the controller."""
    try:
        return load(d)
    except (OSError, ValueError) as e:
        raise _Unloadable(f"{CANNOT_LOAD} {d}: {' '.join(str(e).split())}") from e


def _files_hash(paths: list[Path]) -> str:
    """The fingerprint of a model folder's files: what the controller is built from (its model
    card, ``README.md``, is written from the benchmark's results and is not part of it)."""
    h = hashlib.sha1()
    for p in sorted(paths):
        if p.is_file() and p.name != "README.md":
            h.update(p.name.encode())
            h.update(p.read_bytes())
    return h.hexdigest()[:12]


def folder_fingerprint(d: Path) -> str:
    """The fingerprint of a model folder: a hash of its files' names and bytes."""
    return _files_hash(list(d.iterdir()))


def model_folders(models: Path, case: str) -> dict[str, Path]:
    """``name -> folder`` of the trained controllers ``<models>/<name>_<case>``."""
    out = {}
    if not models.is_dir():
        return out
    for d in sorted(models.iterdir()):
        if not d.is_dir() or not d.name.endswith("_" + case):
            continue
        name = d.name[: -len(case) - 1]
        if "_" in name and name.split("_", 1)[1] + "_" + case in CASES:  # a longer case name
            continue
        if name and ((d / "model.zip").is_file() or (d / "model.json").is_file()):
            out[name] = d
    return out


def _find_folder(c: BuildContext, name: str) -> tuple[Path, str] | None:
    """``(folder, the case it was trained for)`` of the model ``name`` evaluated on ``c.case``:
    the case's own ``<models>/<name>_<case>``, else that of the case whose models it evaluates
    (:data:`MODELS_OF`); None without either."""
    of = MODELS_OF.get(c.case, c.case)
    for case in dict.fromkeys((c.case, of)):
        d = model_folders(c.models, case).get(name)
        if d is not None:
            return d, case
    return None


# ---------------------------------------------------------------------------- the builders
def _uncontrolled(c: BuildContext) -> Built:
    a = np.zeros(c.spec["act_dim"])
    return ConstantPolicy(c.name, c.env_id, c.env_kwargs, a, "a = 0"), "a = 0", "c0"


def _random(c: BuildContext) -> Built:
    d = c.spec["act_dim"]
    return ControllerPolicy(c.name, c.env_id, c.env_kwargs, lambda: RandomController(d)), \
        "U(-1, 1)", "r"


#: how the best constant was chosen, by the case's primary metric
_CHOSEN_BY = {"success": "the most tuning successes", "apex_mean": "the highest tuning apex",
              "episode_return": "the best tuning return"}


def _constant(c: BuildContext, how: str) -> Built:
    a = c.tuned[c.name]
    s = f"{fmt_action(a)} ({how})"
    return ConstantPolicy(c.name, c.env_id, c.env_kwargs, a, s), s, json.dumps(a)


def _best_constant(c: BuildContext) -> Built:
    return _constant(c, _CHOSEN_BY[c.spec["metric"]])


def _apex_constant(c: BuildContext) -> Built:
    return _constant(c, "the highest tuning apex")


def _delayed_feedback(c: BuildContext) -> Built:
    g, k = c.tuned["best_gain"], c.spec["period"]
    return (ControllerPolicy(c.name, c.env_id, c.env_kwargs, lambda: DelayedFeedback(g, k)),
            f"K = {g:g}, k = {k}", f"{g}/{k}")


def _ogy(c: BuildContext) -> Built:
    if "ogy_model" not in c.tuned:
        return None, "no return-map fit", ""
    m = c.tuned["ogy_model"]
    mdl = ReturnMap(m["h_star"], tuple(m["a"]), m["g"], m["g_prev"], m["resid"], m["n_points"])
    return (ControllerPolicy(c.name, c.env_id, c.env_kwargs, lambda: OGYController(mdl, window=0.6)),
            f"h* = {mdl.h_star:.3f}, m = {mdl.m}, fit RMS {mdl.resid:.2f}", json.dumps(m))


def _ogy_section(c: BuildContext) -> Built:
    from lce_jump_env.control.controllers import SectionOGY, section_model

    mdl = section_model(c.env_id, env_kwargs=c.env_kwargs)
    where = ("(y, r, rdot, phi) at each apex" if tuple(mdl.cols) == (0, 2, 3, 4)
             else "(y, ydot, r, phi) at r max")
    s = (f"LQR on {where}, h* = 2.505, |u| <= 1, "
         f"K = [{', '.join(f'{k:.0f}' for k in mdl.K)}]")
    return ControllerPolicy(c.name, c.env_id, c.env_kwargs,
                            lambda: SectionOGY(mdl, window=1.0)), s, s


def mpc_planner(case: str, reference: bool = False) -> tuple[Callable[[int], Any], str]:
    """The sampling planner of ``case`` (one of :data:`MPC_CASES`): its batch-controller factory
    and its setting; ``reference=True``: the full search at every decision (no light search)."""
    from lce_jump_env.control.mpc import expert_for

    env_id, kw = env_of(case)
    h, w_pair, cand = MPC_CASES[case]
    light = {} if reference else MPC_LIGHT
    probe = expert_for(env_id, kw, h, cand, w_pair=w_pair, **light)
    target = f", target h = {h:g}" if h is not None else ""
    s = (f"CEM, {cand} candidates x {probe.cfg.iters} iterations, {probe.cfg.horizon} cycles "
         f"ahead{target}")
    if light:
        s += (f"; a light search of {probe.cfg.light_candidates} first, kept within "
              f"{probe.cfg.light_margin:g} of the last plan's score")
    return (lambda n: expert_for(env_id, kw, h, cand, w_pair=w_pair, **light)), s


def tree_planner(reference: bool = False) -> tuple[Callable[[int], Any], str]:
    """The tree search (:data:`TREE_DEPTH`, :data:`TREE_LEVELS`): its factory and setting;
    ``reference=True``: every sequence simulated from the root at every decision (the same
    actions)."""
    from lce_jump_env.control.tree import TreeConfig, TreeSearchController

    cfg = TreeConfig(depth=TREE_DEPTH, levels=TREE_LEVELS)
    s = (f"every sequence of a in {{{', '.join(f'{a:+g}' for a in cfg.levels)}}} over "
         f"{cfg.depth} beats ({len(cfg.sequences)}) on the simulator, each apex paying "
         f"h - {cfg.offset:g}")
    return (lambda n: TreeSearchController(cfg, reference=reference)), s


def _mpc(c: BuildContext) -> Built:
    if c.case not in MPC_CASES:
        return None, f"only on {', '.join(MPC_CASES)}", ""
    factory, s = mpc_planner(c.case)
    return PlannerPolicy(c.name, c.env_id, c.env_kwargs, factory, s), s, s


def _tree(c: BuildContext) -> Built:
    factory, s = tree_planner()
    return PlannerPolicy(c.name, c.env_id, c.env_kwargs, factory, s), s, s


def _fvi_lqr(c: BuildContext) -> Built:
    """The fvi model of the case, handing over to the section LQR near the orbit."""
    found = _find_folder(c, "fvi")
    if found is None:
        return None, f"no fvi model ({c.models}/fvi_{MODELS_OF.get(c.case, c.case)} missing)", ""
    from lce_jump_env.control.lookahead import FVIController

    d = found[0]
    base = _read(d, load_policy)
    fv = _read(d, FVIController.load)
    if fv.K.ndim == 1:
        s = (f"{base.description}; the section LQR where the sensed q < {FVI_HOLD_Q:g} "
             f"(K = [{', '.join(f'{k:.0f}' for k in fv.K)}])")
    else:  # a stable orbit held by a constant
        s = (f"{base.description}; the constant a = {fv.hold_action:g} where the sensed "
             f"q < {FVI_HOLD_Q:g} (a stable period-{len(fv.K)} orbit)")
    return (PlannerPolicy(c.name, base.env_id, base.env_kwargs,
                          lambda n: FVIController.load(d, hold_q=FVI_HOLD_Q), s),
            s, folder_fingerprint(d) + f"/hold{FVI_HOLD_Q:g}")


def _trained(c: BuildContext) -> Built:
    """A model folder ``<models>/<name>_<case>`` (or of the case in :data:`MODELS_OF`), which
    must have been trained on that case's env."""
    found = _find_folder(c, c.name)
    if found is None:
        return None, f"not trained ({c.models}/{c.name}_{c.case} missing)", ""
    d, trained_for = found
    base_env, base_kw = env_of(trained_for)
    pol = _read(d, load_policy)
    if (pol.env_id != base_env
            or evaluation_kwargs(pol.env_kwargs) != evaluation_kwargs(base_kw)):
        return None, (f"{d} was trained on {pol.env_id} {pol.env_kwargs}, not this case's "
                      f"{base_env} {base_kw}"), ""
    return pol, pol.description, folder_fingerprint(d)


_PERIOD_1 = ("period1_cycle", "hold", "capture", "period1_apex", "hold_apex", "capture_apex")

#: controller name -> its entry; every name here runs by default, in this order (the
#: classical controllers, the model folders of the known kinds, the planners)
CONTROLLER_BUILDERS: dict[str, ControllerEntry] = {
    "uncontrolled": ControllerEntry("policy", _uncontrolled),
    "random": ControllerEntry("policy", _random),
    "best_constant": ControllerEntry("policy", _best_constant),
    "apex_constant": ControllerEntry("policy", _apex_constant,
                                     only_on=("height", "height_cycle", "height_apex")),
    "delayed_feedback": ControllerEntry("policy", _delayed_feedback, one_d=True),
    "ogy": ControllerEntry("policy", _ogy, one_d=True),
    "ogy_section": ControllerEntry("policy", _ogy_section, only_on=_PERIOD_1, one_d=True),
    "ppo": ControllerEntry("policy", _trained),
    "sac": ControllerEntry("policy", _trained),
    "fqi": ControllerEntry("policy", _trained),
    "table": ControllerEntry("policy", _trained),
    "fvi": ControllerEntry("planner", _trained),
    "fvi_lqr": ControllerEntry("planner", _fvi_lqr),
    "mpc": ControllerEntry("planner", _mpc, one_d=True),
    "tree": ControllerEntry("planner", _tree, only_on=("height_cycle",), one_d=True),
}
#: the entry of any other name: a model folder ``<models>/<name>_<case>``
TRAINED = ControllerEntry("policy", _trained)
CONTROLLERS = tuple(CONTROLLER_BUILDERS)


def controller_for(name: str, case: str, tuned: dict[str, Any], models: Path) -> Built:
    """``(policy or None, setting or reason, fingerprint)`` of controller ``name`` on ``case``
    (a model folder that does not load: None and a reason that begins with
    :data:`CANNOT_LOAD`)."""
    entry = CONTROLLER_BUILDERS.get(name, TRAINED)
    if entry.only_on and case not in entry.only_on:
        return None, f"only on {', '.join(entry.only_on)}", ""
    env_id, kw = env_of(case)
    spec = case_spec(case)
    if entry.one_d and spec["act_dim"] != 1:
        return None, "one action dimension only", ""
    try:
        return entry.build(BuildContext(name, case, env_id, kw, spec, tuned, Path(models)))
    except _Unloadable as e:  # a bad folder is reported and skipped
        return None, str(e), ""


def league_of(name: str, policy: Policy | None) -> str:
    """``"planner"`` for a planner's entry or a policy that needs the simulator, else
    ``"policy"``."""
    entry = CONTROLLER_BUILDERS.get(name, TRAINED)
    planner = entry.league == "planner" or (policy is not None and policy.needs_simulator)
    return "planner" if planner else "policy"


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
