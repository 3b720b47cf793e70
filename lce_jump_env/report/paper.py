"""The paper's statements the reproduction checks (figure, parameter, values, expected regime),
their verdict rule, and the small text helpers the reports share (``docs/reproduction.md``, the
long-horizon section of :mod:`lce_jump_env.report.transients`)."""

from __future__ import annotations

import math
from typing import Any

#: The paper's example pairs (Figs. 3, 6, 8, ..., 26): figure, parameter, periodic value, chaotic
#: value, and the number of Poincare points (distinct jump heights) the paper reports for the
#: periodic one (None where it says "regular" or "several").
PAPER_EXAMPLES: tuple[tuple[int, str, float, float, int | None], ...] = (
    (3, "I", 0.47, 0.51, 2), (6, "I", 0.45, 0.52, 2), (8, "C0", 0.39, 0.42, 2),
    (10, "V_L", 0.7, 0.85, 2), (12, "P_ext", 0.2, 0.31, 2), (14, "beta", 0.15, 0.04, 4),
    (16, "n1", 0.61, 0.57, 4), (18, "rho_L", 1.3, 0.9, 2), (20, "alpha", 0.11, 0.09, 2),
    (22, "E", 15000.0, 6000.0, None), (24, "g", 0.95, 0.6, 2), (26, "R_p", 1.2, 1.05, None),
)

#: The paper's bifurcation diagrams (figure, parameter, range). Fig. 27's stated range 0.6-1.0
#: excludes its own examples (1.2, 1.05), so the range around them is drawn too ("27b").
PAPER_DIAGRAMS: tuple[tuple[str, str, float, float], ...] = (
    ("7", "I", 0.45, 0.55), ("9", "C0", 0.35, 0.45), ("11", "V_L", 0.7, 0.9),
    ("13", "P_ext", 0.15, 0.31), ("15", "beta", 0.03, 0.15), ("17", "n1", 0.57, 0.61),
    ("19", "rho_L", 0.9, 1.3), ("21", "alpha", 0.07, 0.11), ("23", "E", 5000.0, 25000.0),
    ("25", "g", 0.6, 1.0), ("27", "R_p", 0.6, 1.0), ("27b", "R_p", 1.05, 1.2),
)

#: The paper's statements on the diagrams: (figure, kind of claim, interval, the paper's words).
#: Open interval ends are nudged inwards by 5e-4 of the range.
PAPER_CLAIMS: tuple[tuple[str, str, float, float, str], ...] = (
    ("7", "periodic", 0.45, 0.50, "periodic for I between 0.45 and 0.5"),
    ("7", "chaotic", 0.5005, 0.55, "predominantly chaotic for I above 0.5"),
    ("9", "chaotic", 0.40, 0.45, "predominantly chaotic once C0 reaches 0.4"),
    ("11", "chaotic", 0.80, 0.90, "mostly chaotic once V_L reaches 0.8"),
    ("13", "periodic", 0.15, 0.20, "periodic for P_ext in 0.15-0.2"),
    ("13", "periodic", 0.24, 0.26, "periodic for P_ext in 0.24-0.26"),
    ("13", "switching", 0.2005, 0.2395, "switches between periodic and chaotic in 0.2-0.24"),
    ("13", "switching", 0.2605, 0.31, "switches between periodic and chaotic in 0.26-0.31"),
    ("15", "chaotic", 0.03, 0.10, "predominantly chaotic for beta in 0.03-0.1"),
    ("15", "periodic", 0.10, 0.15, "mainly periodic for beta in 0.1-0.15"),
    ("17", "switching", 0.57, 0.61, "frequent transitions between periodicity and chaos"),
    ("19", "periodic", 1.07, 1.10, "periodic for rho_L in 1.07-1.1"),
    ("19", "periodic", 1.20, 1.30, "periodic for rho_L in 1.2-1.3"),
    ("19", "switching", 0.9, 1.0695, "switches frequently in 0.9-1.07"),
    ("19", "switching", 1.1005, 1.1995, "switches frequently in 1.1-1.2"),
    ("21", "switching", 0.07, 0.11, "no regularity"),
    ("23", "switching", 5000.0, 25000.0, "no clear boundary between periodic and chaotic"),
    ("25", "periodic", 0.81, 1.0, "periodic for g in 0.81-1"),
    ("25", "chaotic", 0.6, 0.8095, "primarily chaotic for g in 0.6-0.81"),
    ("27", "switching", 0.6, 1.0, "no clear boundary between periodic and chaotic"),
    ("27b", "switching", 1.05, 1.2, "no clear boundary (applied to the examples' range)"),
)


def _pct(x: float) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{100 * x:.0f}%"


def _short(reg) -> str:
    """Compact regime text: 'P2, 2 heights', 'chaotic', 'rest'."""
    if reg.kind == "periodic":
        h = reg.distinct_heights
        return f"P{reg.period}, {h} height{'s' if h != 1 else ''}"
    return {"no_jump": "no jump"}.get(reg.kind, reg.kind)


def _z_two(p1: float, n1: int, p2: float, n2: int) -> float:
    """Two-proportion z statistic (0 when both are 0 or 1)."""
    p = (p1 * n1 + p2 * n2) / (n1 + n2)
    if p in (0.0, 1.0):
        return 0.0
    return (p1 - p2) / math.sqrt(p * (1 - p) * (1 / n1 + 1 / n2))


def claim_verdict(res, kind: str, a: float, b: float) -> dict[str, Any]:
    """The verdict on a range statement of the paper from a bifurcation result ``res``."""
    s = res.interval_summary(a, b)
    sel = [i for i, v in enumerate(res.values) if a - 1e-12 <= v <= b + 1e-12]
    per = [res.runs[i][0].regime.kind == "periodic" for i in sel]
    switches = int(sum(1 for x, y in zip(per, per[1:]) if x != y))
    s["switches"] = switches
    if kind == "periodic":
        f = s["periodic"]
        verdict = "agrees" if f >= 0.8 else ("partly" if f >= 0.5 else "differs")
    elif kind == "chaotic":
        f = s["chaotic"]
        verdict = "agrees" if f >= 0.5 else ("partly" if f >= 0.25 else "differs")
    else:
        ok = min(s["periodic"], s["chaotic"]) >= 0.1 and switches >= 3
        verdict = "agrees" if ok else "differs"
    s["verdict"] = verdict
    return s
