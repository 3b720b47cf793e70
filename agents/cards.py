"""The model card (``README.md``) of every shipped controller, from its own records and the
benchmark's table.

    python -m agents.cards            # write lce_jump_env/models/*/README.md
    python -m agents.cards --check    # exit 1 if a card differs from what its records give

A card says what the controller is and what it reads, the env to make for it, the command that
trained it and its minutes (``meta.json``), and its rows of the benchmark's tables (its 200
seeds, by condition, from ``docs/benchmark.csv``).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path
from typing import Any, Sequence

from lce_jump_env.control.policies import MODELS, load_policy

from .lib.provenance import training_time
from .lib.registry import CASES, MODELS_OF

__all__ = ["card", "main"]

#: the benchmark's tables, newest first: a row of an earlier one for the same (task,
#: controller, condition) is superseded (one table now: the report of the committed cells)
BENCHMARK_CSVS = (Path("docs/benchmark.csv"),)


def read_rows(paths: Sequence[Path]) -> list[dict[str, str]]:
    """The rows of the benchmark's CSVs ``paths`` (newest first): one per (task, controller,
    condition), the newest."""
    seen, out = set(), []
    for path in paths:
        with open(path, newline="") as f:
            for r in csv.DictReader(f):
                key = (r["task"], r["controller"], r["condition"])
                if key not in seen:
                    seen.add(key)
                    out.append(dict(r))
    return out


def _split(name: str) -> tuple[str, str | None]:
    """``(controller, benchmark case)`` of a folder ``<controller>_<case>`` (the longest case)."""
    cases = sorted((c for c in CASES if name.endswith("_" + c)), key=len, reverse=True)
    return (name[: -len(cases[0]) - 1], cases[0]) if cases else (name, None)


def _pct(row: dict[str, str], key: str) -> str:
    if not row[key]:
        return "-"
    v, lo, hi = (float(row[k]) for k in (key, f"{key}_lo", f"{key}_hi"))
    return f"{100 * v:.1f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def _num(row: dict[str, str], key: str) -> str:
    v = float(row[key] or "nan")
    return "-" if math.isnan(v) else f"{v:.3f}"


def _versus(row: dict[str, str]) -> str:
    p = float(row["vs_p"] or "nan")
    return row["vs_best_constant"] + ("" if math.isnan(p) else f" (p = {p:.2g})")


def _commands(meta: dict[str, Any], folder: Path) -> list[str]:
    cmds = meta.get("commands") or [s.get("command") for s in meta.get("segments", [])]
    cmds = [c for c in cmds if c]
    if not cmds and (folder / "command.txt").is_file():
        cmds = [(folder / "command.txt").read_text().strip()]
    return cmds


def card(folder: Path, rows: list[dict[str, str]]) -> str:
    """The text of the model card of ``folder`` (``rows``: the benchmark's CSV rows)."""
    pol = load_policy(folder)
    meta = json.loads((folder / "meta.json").read_text()) if (folder / "meta.json").is_file() else {}
    controller, case = _split(folder.name)
    kw = ", ".join(f"{k}={v!r}" for k, v in pol.env_kwargs.items())
    make = f"gym.make({pol.env_id!r}{', ' + kw if kw else ''})"
    league = ("a planner: it simulates the plant (`needs_simulator`; `policy.reset(seed, env)` "
              "is given the env)" if pol.needs_simulator else
              "a policy: it acts from the observation alone")
    t = training_time(folder)
    minutes = f"{t['total_minutes']:.1f} min"
    if t["builds_on"]:
        minutes += f" (with the value it builds on, `{t['builds_on']}`)"
    out = [f"# {folder.name}", "", pol.description.strip() or pol.name, "", "| | |", "|---|---|",
           f"| kind | {pol.name}, {league} |",
           f"| env | `{make}` |",
           f"| load | `lce_jump_env.load_policy({folder.name!r})` |",
           f"| training | {minutes} on a 2-core machine |"]
    out += [f"| command | `{c}` |" for c in _commands(meta, folder)]
    # the cases that evaluate its models (the CSV names a case's column "task")
    cases = [case] + [c for c, of in MODELS_OF.items() if of == case] if case else []
    mine = [r for r in rows if r["task"] in cases and r["controller"] == controller]
    out += ["", "## Benchmark", ""]
    if not mine:
        out.append("Not in `docs/benchmark.csv` (no benchmark task evaluates it).")
    else:
        out += ["The benchmark's 200 seeds (`python -m agents.benchmark`; `docs/benchmark.md`): "
                "success with its 95 % interval, mean apex height, mean return, the paired test "
                "against the best constant (on the task's own measure).", "",
                "| case | condition | seeds | success | mean apex | return | vs the best constant |",
                "|---|---|---|---|---|---|---|"]
        out += [f"| {r['task']} | {r['condition']} | {r['n_seeds']} | {_pct(r, 'success')} | "
                f"{_num(r, 'apex_mean')} | {_num(r, 'episode_return')} | {_versus(r)} |"
                for r in mine]
    return "\n".join(out) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.cards", description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="only compare; exit 1 on a stale card")
    ap.add_argument("--benchmark", nargs="+", default=[str(p) for p in BENCHMARK_CSVS],
                    help="the benchmark's CSVs, newest first")
    args = ap.parse_args(argv)
    rows = read_rows([Path(p) for p in args.benchmark])
    stale = []
    for d in sorted(p for p in MODELS.iterdir() if p.is_dir()):
        text = card(d, rows)
        path = d / "README.md"
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(d.name)
        else:
            path.write_text(text)
            print(f"wrote {path}")
    if stale:
        print(f"stale model cards (run python -m agents.cards): {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
