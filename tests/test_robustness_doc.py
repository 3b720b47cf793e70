"""docs/robustness.md quotes the benchmark's table (docs/benchmark.csv, rebuilt
from the committed cells by ``python -m agents.benchmark --report``): every number, as computed."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CONDITIONS = ("nominal", "noise_1e-4", "noise_1e-3", "no_phi", "mismatch", "mismatch_5", "drift",
              "combined")
#: the page's rows: (task, controller, metric)
ROWS = [("period1_apex", "table"), ("period1_apex", "table_adaptive"),
        ("period1_apex", "best_constant"), ("period2_cycle", "table"),
        ("period2_cycle", "table_scan"), ("period2_cycle", "best_constant"), ("height_apex", "fqi"), ("height_apex", "fqi_family"),
        ("height_apex", "best_constant")]


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


@pytest.mark.nojit
def test_the_robustness_page_quotes_its_report():
    with open(ROOT / "docs" / "benchmark.csv", newline="") as f:
        got = {(r["task"], r["controller"], r["condition"]): r for r in csv.DictReader(f)}
    page = (ROOT / "docs" / "robustness.md").read_text()
    table = page[page.index("| goal | policy |"):].split("\n\n")[0].splitlines()[2:]
    assert len(table) == len(ROWS)
    for (task, ctrl), line in zip(ROWS, table):
        values = _cells(line)[2:]
        for cond, text in zip(CONDITIONS, values):
            r = got.get((task, ctrl, cond))
            if r is None:  # a cell not computed is a dash, never a number
                assert text == "-", (task, ctrl, cond, text)
                continue
            if task == "height_apex":
                assert text == f"{float(r['apex_mean']):.2f}", (task, ctrl, cond)
            else:
                pct = 100 * float(r["success"])
                assert text == f"{pct:.1f} %".replace(".0 %", " %"), (task, ctrl, cond, text)
    # the prose's numbers
    holds = 100 * float(got[("period1_apex", "table", "noise_1e-3")]["holds"])
    assert f"only {holds:.1f} %" in page
    p = float(got[("period2_cycle", "table", "mismatch")]["vs_p"])
    assert f"p = {p:.2f}" in page
    gain = float(got[("height_apex", "fqi", "mismatch_5")]["apex_mean"]) / \
        float(got[("height_apex", "best_constant", "mismatch_5")]["apex_mean"]) - 1
    assert re.search(rf"it is \+{100 * gain:.0f} %", page)
    adaptive = 100 * float(got[("period1_apex", "table_adaptive", "mismatch")]["success"])
    assert f"It lands {adaptive:.1f} % of the +-2 % plants" in page
    fam = float(got[("height_apex", "fqi_family", "mismatch_5")]["apex_mean"]) / \
        float(got[("height_apex", "best_constant", "mismatch_5")]["apex_mean"]) - 1
    assert f"jumps +{100 * fam:.0f} % above the constant" in page
    r = got[("period1_apex", "table_adaptive", "noise_1e-3")]
    assert f"noise it lands {100 * float(r['success']):.0f} % and holds {100 * float(r['holds']):.1f} %" in page
    m5 = 100 * float(got[("period1_apex", "table_adaptive", "mismatch_5")]["success"])
    assert f"plants it lands {m5:.0f} %" in page
    for cond, text in (("mismatch", "It lands {:.1f} % of the +-2 % plants"),
                       ("mismatch_5", "{:.0f} % of the +-5 % plants"),
                       ("combined", "{:.1f} % in the combined column")):
        r = got[("period2_cycle", "table_scan", cond)]
        assert text.format(100 * float(r["success"])) in page, cond
