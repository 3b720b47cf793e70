"""The benchmark's statistics of a cell and its report (``python -m agents.benchmark``):
``benchmark.md`` (protocol, the leaderboard of every id, goals, then per id every controller
that runs on it ranked best first with its settings and tuning, cost, notes, figures),
``benchmark.csv`` (a row per cell and condition) and ``figures/benchmark_overview.png``."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .metrics import mean_ci
from .registry import (CONDITION_LABELS, EVAL_SEED, N_TUNE, TUNE_SEED, case_spec, env_of,
                       fmt_action)
from .stats import mcnemar, paired_bootstrap, wilson_ci

#: the notes appended to ``benchmark.md`` (beside the benchmark script)
NOTES = Path(__file__).resolve().parent.parent / "benchmark_notes.md"


# ----------------------------------------------------------------------------------------------
# statistics of a cell
# ----------------------------------------------------------------------------------------------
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
                  conditions: list[str], wall: float, models: Path | None = None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for case, tr in res["cases"].items():
        for name, cr in tr["controllers"].items():
            for cond, cell in cr.get("cells", {}).items():
                s = summary(cell)
                r = {"task": case, "controller": name, "league": cr["league"], "condition": cond,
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
    # a case's column keeps the name "task" (the committed docs/benchmark.csv and the model
    # cards read it)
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
    cell_s = sum(cell["wall_s"] for tr in res["cases"].values()
                 for cr in tr["controllers"].values() for cell in cr.get("cells", {}).values())
    L = ["# Chaos-control benchmark", "",
         f"Generated by `{command}`: {cell_s / 60:.0f} min of wall time for its cells when they "
         f"ran (this invocation took {wall / 60:.1f} min, the rest came from its cache) on the "
         f"2-core machine, shared with other jobs. `benchmark.csv` (beside this file) has every cell and "
         f"condition with the interval ends and each cell's wall time.", "",
         "**Protocol.** One episode per evaluation seed and controller: "
         f"{n_seeds} seeds ({EVAL_SEED} .. {EVAL_SEED + n_seeds - 1}) for every controller"
         + ("" if n_planner >= n_seeds else
            f" except the sampling planner `mpc` ({n_planner} seeds, the first of the same list, "
            "and its comparisons are on those)") + ". Episodes run batched on the vector env; a test "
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
         "seeds with observation noise of 1e-4 and 1e-3 observation scales on every measured "
         "channel, the apex heights included (`obs_noise`), the "
         "cis fraction not observed (`observe_phi=False`), a plant drawn within +-2 % and "
         "+-5 % of the nominal parameters (`param_jitter`; only plants that beat), the lamp's "
         "intensity and the substrate's stiffness drifting by up to 2 % over the episode "
         "(`drift=0.02`), and the 1e-3 noise, no phi and the +-2 % plant at once. Planners plan on the nominal model from "
         "the sensed state; without phi they predict it with their model. Tuning of the "
         f"classical controllers uses seeds {TUNE_SEED} .. {TUNE_SEED + N_TUNE - 1}.", ""]
    L += leaderboard(res)
    L += goals(res)
    rob = [c for c in conditions if c != "nominal"]
    for case, tr in res["cases"].items():
        L += case_section(case, tr, rob)
    L += timing_lines(res, n_seeds)
    if models is not None and Path(models).is_dir():
        L += training_lines(Path(models))
    if NOTES.is_file():
        L += [NOTES.read_text().rstrip(), ""]
    L += ["## Figures", ""] + [f"![{f}](figures/{f})" for f in figs] + [""]
    (out / "benchmark.md").write_text("\n".join(L))


#: what each axis value asks of a controller, for the heading of an id's leaderboard
_AXIS_TEXT = {
    "task": {"periodic": "period-1 jumping", "period2": "period-2 jumping",
             "height": "the highest jumps", "chaotic": "chaotic jumping in a narrow band",
             "target_height": "a target height"},
    "actuator": {"intensity": "the light's intensity", "painting_radius": "the painting radius",
                 "both": "intensity and painting radius"},
    "decision": {"fixed": "every 0.5 time units", "cycle": "once per beat",
                 "apex": "once per apex of a jump"},
    "start": {"chaos": "from the chaos", "hold": "from 1e-3 off the h = 2.505 orbit",
              "capture": "from 1e-2 off the h = 2.505 orbit"},
}


def id_heading(case: str) -> str:
    """``LCEBalloonJumpApex-v0``: what its axes ask (the case name as the cells call it)."""
    from lce_jump_env.envs.variants import AXES_OF

    env_id, kw = env_of(case)
    ax = AXES_OF.get(env_id)
    what = "" if ax is None else (
        f": {_AXIS_TEXT['task'][ax['task']]} {_AXIS_TEXT['start'][ax['start']]}, with "
        f"{_AXIS_TEXT['actuator'][ax['actuator']]}, deciding {_AXIS_TEXT['decision'][ax['decision']]}")
    extra = f" with `{json.dumps(kw)}`" if kw else ""
    return f"`{env_id}`{extra}{what} (case `{case}`)"


def _rank_key(s: dict[str, Any], metric: str) -> tuple[float, ...]:
    """Higher is better: success then holding, or the mean of the metric."""
    if metric == "success":
        return (s["success"][0], s.get("holds", (0.0,))[0], s["on_target"][0])
    v = s[metric][0]
    return (v if math.isfinite(v) else -math.inf,)


def ranked(tr: dict[str, Any], metric: str, league: str | None = None
           ) -> list[tuple[str, dict[str, Any], dict[str, Any]]]:
    """``(name, controller record, nominal summary)`` of the controllers of a case that have a
    nominal cell (of ``league``, or all), best first; ties keep the registry's order."""
    rows = []
    for name, cr in tr["controllers"].items():
        cell = cr.get("cells", {}).get("nominal")
        if cell is None or (league is not None and cr["league"] != league):
            continue
        rows.append((name, cr, summary(cell)))
    return sorted(rows, key=lambda r: _rank_key(r[2], metric), reverse=True)


def _why(cr: dict[str, Any]) -> str:
    """A controller's reason for having no cell, in a few words."""
    setting = cr["setting"]
    if cr.get("applies"):
        return "not run yet"
    if setting.startswith(("not trained", "no fvi model")):
        return "not trained for this id"
    if setting.startswith("only on"):
        return "made for other ids"
    if setting.startswith("one action dimension"):
        return "one action only"
    return setting


def why_none(tr: dict[str, Any], league: str, skip: tuple[str, ...] = ()) -> str:
    """Why no controller of ``league`` has a nominal cell on a case: the controllers grouped by
    their reason (not trained for this id, made for other ids, one action only, not run yet)."""
    from .registry import CONTROLLER_BUILDERS

    groups: dict[str, list[str]] = {}
    for name, cr in tr["controllers"].items():
        entry = CONTROLLER_BUILDERS.get(name)
        of = entry.league if entry is not None else cr["league"]
        if of != league or name in skip or "nominal" in cr.get("cells", {}):
            continue
        groups.setdefault(_why(cr), []).append(f"`{name}`")
    return "; ".join(f"{', '.join(names)}: {why}" for why, names in groups.items())


def leaderboard(res: dict[str, Any]) -> list[str]:
    """One line per id: its best policy, its best planner and its best constant, nominal."""
    L = ["## Leaderboard", "",
         "The best policy (acts from its observation) and the best planner (simulates the "
         "nominal model) of every id on the nominal plant, beside the best constant light on the "
         "same seeds (where none runs on an id, why); an id's section below ranks every "
         "controller that runs on it.", "",
         "| id | metric | best policy | best planner | best constant |", "|---|---|---|---|---|"]
    for case, tr in res["cases"].items():
        metric = case_spec(case)["metric"]
        label = {"success": "success", "apex_mean": "mean apex", "episode_return": "return"}[metric]

        def best(league: str, skip: tuple[str, ...] = ()) -> str:
            for name, cr, s in ranked(tr, metric, league):
                if name not in skip:
                    c = cr.get("vs_best_constant", {}).get("nominal")
                    if league == "policy" and c and c["verdict"] != "better":
                        return (f"none above the constant (best: `{name}` "
                                f"{_primary(s, metric)}, {c['verdict']})")
                    return f"`{name}` {_primary(s, metric)}" + (" (better)" if c else "")
            return "none (" + (why_none(tr, league, skip) or "no controller of this kind ran") + ")"

        const = next((f"{_primary(s, metric)}" for name, cr, s in ranked(tr, metric)
                      if name == "best_constant"), "-")
        pol = best("policy", skip=("best_constant", "apex_constant", "uncontrolled", "random"))
        env_id, _ = env_of(case)
        L.append(f"| [`{env_id}`](#{case}) | {label} | {pol} | {best('planner')} | {const} |")
    return L + [""]


def case_section(case: str, tr: dict[str, Any], rob: list[str]) -> list[str]:
    """An id's leaderboard: every controller with a nominal cell, best first, then their
    settings and the classical controllers' tuning."""
    metric = case_spec(case)["metric"]
    label = {"success": "success", "apex_mean": "mean apex", "episode_return": "return"}[metric]
    L = [f'<a id="{case}"></a>', "", f"## {id_heading(case)}", ""]
    rows = ranked(tr, metric)
    if not rows:
        return L + ["No controller has a nominal cell here yet.", ""]
    L += ["| rank | controller | league | seeds | success | holds 240 beats | on target | mean apex "
          "| return | effort | vs best constant | "
          + " | ".join(f"{label}: {CONDITION_LABELS[c]}" for c in rob) + " |",
          "|" + "---|" * (11 + len(rob))]
    for i, (name, cr, s) in enumerate(rows, 1):
        robs = []
        for c in rob:
            rc = cr.get("cells", {}).get(c)
            robs.append(_primary(summary(rc), metric) if rc else "-")
        L.append(
            f"| {i} | {name} | {cr['league']} | {s['n']} | "
            f"{_pct(s['success']) if 'success' in s else 'n/a'} | "
            f"{_pct(s['holds']) if 'holds' in s else 'n/a'} | "
            f"{_num(s['on_target']) if 'on_target' in s else 'n/a'} | {_num(s['apex_mean'])} | "
            f"{_num(s['episode_return'], 1)} | {_num(s['control_effort'], 3)} | "
            f"{_cmp_text(cr.get('vs_best_constant', {}).get('nominal'))} | "
            + " | ".join(robs) + " |")
    L += ["", "Settings:", ""] + [f"- `{name}`: {cr['setting']}" for name, cr, _ in rows] + [""]
    t = tr.get("tuned", {})
    if t:
        what = label if metric != "success" else "success rate"
        sw = ", ".join(f"{fmt_action(json.loads(a))[4:]}: {v[0]:.3g} / {v[1]:.1f}"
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
    return L



def timing_lines(res: dict[str, Any], n_seeds: int) -> list[str]:
    per: dict[str, list[float]] = {}
    for tr in res["cases"].values():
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


def training_lines(models: Path) -> list[str]:
    """The training time of every model folder under ``models`` (read from the ``meta.json``
    its run wrote; a table's total includes the fvi value it is built on), and which policies
    are within the issue's budget of :data:`BUDGET_MINUTES` minutes."""
    from .provenance import BUDGET_MINUTES, training_time

    rows = [training_time(d) for d in sorted(Path(models).iterdir()) if (d / "meta.json").is_file()]
    if not rows:
        return []
    L = ["## Training time", "",
         f"Wall minutes of each shipped model's training run on the 2-core machine, from its "
         f"`meta.json` (a table's total adds the fvi value it looks ahead on); the budget of a "
         f"policy is {BUDGET_MINUTES:.0f} min. Regenerate: "
         f"`python -m agents.benchmark --training`.",
         "", "| model | kind | algo | minutes | builds on | total | within budget |",
         "|---|---|---|---|---|---|---|"]
    for t in rows:
        within = t["total_minutes"] <= BUDGET_MINUTES
        L.append(f"| {t['name']} | {'policy' if t['policy'] else 'planner'} | {t['algo']} | "
                 f"{t['minutes']:.1f} | {t['builds_on'] or '-'} | {t['total_minutes']:.1f} | "
                 f"{'yes' if within else '**no**'} |")
    over = [t["name"] for t in rows if t["policy"] and t["total_minutes"] > BUDGET_MINUTES]
    n_pol = sum(t["policy"] for t in rows)
    L += ["", f"{n_pol - len(over)} of {n_pol} policies train within the budget"
          + (f"; over it: {', '.join(f'`{o}`' for o in over)}." if over else "."), ""]
    return L


GOALS = (("period 1 from the chaos", ("periodic", "period1_cycle", "coating", "dual",
                                      "period1_apex")),
         ("period 2", ("period2", "period2_cycle")),
         ("height", ("height", "height_cycle", "height_apex")),
         ("chaotic", ("chaotic",)))


def _noise_success(cr: dict[str, Any]) -> float:
    """The success rate of a controller's cell at 1e-4 sensor noise (NaN without one)."""
    n4 = cr.get("cells", {}).get("noise_1e-4")
    return summary(n4)["success"][0] if n4 else math.nan


def _period1_ok(cr: dict[str, Any], v: float) -> bool:
    """Whether a policy meets the period-1 goal: 90 % nominal and 80 % at 1e-4 noise."""
    return bool(v >= 0.9 and _noise_success(cr) >= 0.8)


def goals(res: dict[str, Any]) -> list[str]:
    """The issue's goals for policies, read off the cells (best policy per goal)."""
    L = ["## Goals for policies (no simulator at run time)", ""]
    for goal, cases in GOALS:
        best = None
        for case in cases:
            tr = res["cases"].get(case)
            if tr is None:
                continue
            metric = case_spec(case)["metric"]
            for name, cr in tr["controllers"].items():
                if cr["league"] != "policy" or name in ("best_constant", "apex_constant") or \
                        "nominal" not in cr.get("cells", {}):
                    continue
                s = summary(cr["cells"]["nominal"])
                v = s["success"][0] if metric == "success" else s[metric][0]
                c = cr.get("vs_best_constant", {}).get("nominal")
                # period 1: a policy that meets both of its numbers before a higher nominal one
                key = (_period1_ok(cr, v) if goal == "period 1 from the chaos" else False, v)
                if best is None or key > best[0]:
                    best = (key, case, name, s, c, cr)
        if best is None:
            L.append(f"- **{goal}**: no policy evaluated.")
            continue
        (_, v), case, name, s, c, cr = best
        metric = case_spec(case)["metric"]
        if goal == "period 1 from the chaos":
            r4 = _noise_success(cr)
            ok = _period1_ok(cr, v)
            txt = (f"best policy `{name}` on `{case}`: {_pct(s['success'])}, under noise 1e-4 "
                   f"{'-' if not math.isfinite(r4) else f'{100 * r4:.0f} %'} (goal: 90 % and 80 %)")
        elif goal == "period 2":
            ok = v >= 0.9 and bool(c) and c["verdict"] == "better"
            txt = (f"best policy `{name}` on `{case}`: {_pct(s['success'])}, vs best constant "
                   f"{_cmp_text(c)} (goal: 90 %, significantly better)")
        elif goal == "height":
            ok = bool(c) and c["verdict"] == "better" and c["low"] > 0 and c.get("rel", 0) >= 0.10
            txt = (f"best policy `{name}` on `{case}`: mean apex {_num(s['apex_mean'])}, vs best "
                   f"constant {_cmp_text(c)}, {100 * (c or {}).get('rel', math.nan):+.1f} % "
                   f"(goal: significantly better by at least 10 %)")
        else:
            ok = bool(c) and c["verdict"] == "better"
            txt = (f"best policy `{name}` on `{case}`: return {_num(s['episode_return'], 1)}, vs "
                   f"best constant {_cmp_text(c)} (goal: significantly better)")
        L.append(f"- **{goal}**: {'reached' if ok else 'not reached'}; {txt}.")
    for case in ("hold", "capture", "hold_apex", "capture_apex"):
        tr = res["cases"].get(case)
        if tr is None:
            continue
        parts = []
        for name, cr in tr["controllers"].items():
            cell = cr.get("cells", {}).get("nominal")
            if cell is not None and name not in ("uncontrolled", "random"):
                parts.append(f"`{name}` ({cr['league']}) {_pct(summary(cell)['success'])}")
        near = 1e-3 if case.startswith("hold") else 1e-2
        at = ", one decision per apex" if case.endswith("_apex") else ""
        L.append(f"- graded step **{case}** (starts within {near:g} of the h = 2.505 orbit{at}): "
                 + ", ".join(parts) + ".")
    return L + [""]


def plots(res: dict[str, Any], out: Path) -> list[str]:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    out.mkdir(parents=True, exist_ok=True)
    cases = list(res["cases"])
    if not cases:  # a report of no cells (--report before any was computed)
        return []
    fig, axes = plt.subplots(len(cases), 1, figsize=(9, 2.3 * len(cases)), squeeze=False)
    for ax, case in zip(axes[:, 0], cases):
        metric = case_spec(case)["metric"]
        names, vals, lo, hi, col = [], [], [], [], []
        for name, cr in res["cases"][case]["controllers"].items():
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
        ax.set_title(f"{case} (blue: policies, orange: planners; 95 % intervals)", fontsize=9)
    fig.tight_layout()
    name = "benchmark_overview.png"
    fig.savefig(out / name, dpi=90)
    plt.close(fig)
    return [name]
