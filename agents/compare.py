"""Paired comparison of two cells of the benchmark's cache: any two controllers, also on two
cases that share their seeds and starts (e.g. the same LQR at two sections).

    python -m agents.compare hold_apex:ogy_section hold:ogy_section
    python -m agents.compare height_cycle:fqi height_cycle:ppo --metric apex_mean
    python -m agents.compare period1_cycle:fvi_lqr period1_cycle:fvi --condition noise_1e-4

The cells are what ``python -m agents.benchmark`` stored (``--cache``, default the committed
``docs/benchmark_cells.json.gz``): one outcome per seed. Success rates are compared by McNemar's
exact test on the discordant seeds, a continuous metric by a paired bootstrap of the mean
difference (:mod:`agents.lib.stats`). The two cells must hold the same seeds.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .lib.cells import CELLS_FILE, read_cells
from .lib.registry import CACHE_VERSION, CASES, CONDITIONS, case_spec
from .lib.stats import mcnemar, paired_bootstrap

__all__ = ["find_cell", "compare"]

METRICS = ("success", "holds", "apex_mean", "episode_return", "on_target", "control_effort")


def find_cell(cache: dict[str, Any], case: str, name: str, condition: str = "nominal"
              ) -> tuple[str, dict[str, Any]]:
    """``(key, cell)`` of controller ``name`` on ``case`` under ``condition`` in ``cache``."""
    if case not in CASES:
        raise ValueError(f"unknown case {case!r}; expected one of {sorted(CASES)}")
    if condition not in CONDITIONS:
        raise ValueError(f"unknown condition {condition!r}; expected one of {list(CONDITIONS)}")
    prefix = f"v{CACHE_VERSION}/{case}/{name}/{condition}/"
    keys = sorted(k for k in cache if k.startswith(prefix))
    if not keys:
        have = sorted({k.split("/")[2] for k in cache if k.startswith(f"v{CACHE_VERSION}/{case}/")})
        raise KeyError(f"no cell of {name!r} on {case} ({condition}) in the cache; it has "
                       f"{have or 'nothing'} there: run python -m agents.benchmark --cases {case} "
                       f"--controllers {name} --conditions {condition} first")
    if len(keys) > 1:
        raise KeyError(f"{len(keys)} cells of {name!r} on {case} ({condition}), from different "
                       f"settings of the controller: {keys}; keep one (a fresh cache file)")
    return keys[0], cache[keys[0]]


def _values(cell: dict[str, Any], metric: str) -> tuple[list[int], np.ndarray]:
    eps = cell["episodes"]
    v = [e.get(metric) for e in eps]
    if all(x is None for x in v):
        raise ValueError(f"the cell has no {metric!r} (a case without it?)")
    return [int(e["seed"]) for e in eps], np.array([math.nan if x is None else float(x)
                                                     for x in v])


def compare(cache: dict[str, Any], a: str, b: str, condition: str = "nominal",
            metric: str | None = None) -> dict[str, Any]:
    """The paired comparison of cells ``a`` and ``b`` (each ``"case:controller"``)."""
    cells = []
    for spec in (a, b):
        case, sep, name = spec.partition(":")
        if not sep or not case or not name:
            raise ValueError(f"{spec!r}: expected CASE:CONTROLLER, e.g. hold_apex:ogy_section")
        cells.append((case, name) + find_cell(cache, case, name, condition))
    metric = metric or case_spec(cells[0][0])["metric"]
    if metric not in METRICS:
        raise ValueError(f"unknown metric {metric!r}; expected one of {list(METRICS)}")
    (sa, va), (sb, vb) = _values(cells[0][3], metric), _values(cells[1][3], metric)
    if sa != sb:
        raise ValueError(f"the cells hold different seeds ({len(sa)}: {sa[:3]}..., {len(sb)}: "
                         f"{sb[:3]}...): no pairs")
    out: dict[str, Any] = {"a": a, "b": b, "condition": condition, "metric": metric,
                           "seeds": len(sa), "keys": [c[2] for c in cells]}
    if metric in ("success", "holds"):
        ok = np.isfinite(va) & np.isfinite(vb)
        t = mcnemar(va[ok] > 0.5, vb[ok] > 0.5)
        out.update(mean_a=float(np.mean(va[ok])), mean_b=float(np.mean(vb[ok])), pairs=int(ok.sum()),
                   a_only=t.a_only, b_only=t.b_only, p=t.p,
                   verdict="a better" if t.a_better else "b better" if t.b_better else "no difference")
    else:
        d = paired_bootstrap(va, vb)
        out.update(mean_a=float(np.nanmean(va)), mean_b=float(np.nanmean(vb)), pairs=d.n,
                   diff=d.mean, low=d.low, high=d.high, p=d.p,
                   verdict="a better" if d.p < 0.05 and d.mean > 0 else
                   "b better" if d.p < 0.05 and d.mean < 0 else "no difference")
    return out


def _text(r: dict[str, Any]) -> str:
    head = (f"{r['a']} vs {r['b']} ({r['condition']}, {r['metric']}, {r['pairs']} paired seeds): "
            f"{r['mean_a']:.4g} vs {r['mean_b']:.4g}; ")
    if "a_only" in r:
        return head + (f"McNemar {r['a_only']}:{r['b_only']} (only a : only b), p = {r['p']:.3g}"
                       f" -> {r['verdict']}")
    return head + (f"paired difference {r['diff']:+.4g} [{r['low']:+.4g}, {r['high']:+.4g}], "
                   f"p = {r['p']:.3g} -> {r['verdict']}")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.compare",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("a", help="CASE:CONTROLLER, e.g. hold_apex:ogy_section")
    ap.add_argument("b", help="CASE:CONTROLLER on the same seeds")
    ap.add_argument("--condition", default="nominal", choices=list(CONDITIONS))
    ap.add_argument("--metric", choices=METRICS, help="default: the first case's primary metric")
    ap.add_argument("--cache", default=CELLS_FILE)
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    args = ap.parse_args(argv)
    p = Path(args.cache)
    if not p.is_file():
        ap.error(f"no benchmark cache at {p}: run python -m agents.benchmark first (or --cache)")
    try:
        r = compare(read_cells(p), args.a, args.b, args.condition, args.metric)
    except (KeyError, ValueError) as e:
        ap.error(str(e.args[0]) if e.args else str(e))
    print(json.dumps(r, indent=2) if args.json else _text(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
