"""``python -m agents.compare``: the paired comparison of two cells of the benchmark's cache."""

from __future__ import annotations

import json

import pytest

from agents.compare import compare, find_cell, main
from agents.lib.registry import CACHE_VERSION


def _cell(success, apex):
    return {"setting": "x", "episodes": [
        {"seed": 20000 + i, "success": s, "apex_mean": h, "episode_return": 0.0}
        for i, (s, h) in enumerate(zip(success, apex))]}


def _cache():
    v = CACHE_VERSION
    return {"version": v,
            f"v{v}/hold_apex/ogy_section/nominal/K1/beating": _cell([1] * 30 + [0] * 10, [2.5] * 40),
            f"v{v}/hold/ogy_section/nominal/K2/beating": _cell([1] * 20 + [0] * 20, [2.6] * 40),
            f"v{v}/hold/ogy_section/mismatch/K2/beating": _cell([1] * 20, [2.6] * 20),
            f"v{v}/hold/best_constant/nominal/a/beating": _cell([0] * 40, [2.5 + 0.01 * i for i in range(40)]),
            f"v{v}/hold/best_constant/nominal/b/beating": _cell([0] * 40, [2.5] * 40)}


def test_success_is_compared_by_mcnemar_on_the_same_seeds():
    r = compare(_cache(), "hold_apex:ogy_section", "hold:ogy_section")
    assert (r["a_only"], r["b_only"], r["seeds"]) == (10, 0, 40)
    assert r["p"] == pytest.approx(2 * 0.5 ** 10) and r["verdict"] == "a better"
    assert (r["mean_a"], r["mean_b"]) == (0.75, 0.5)
    r = compare(_cache(), "hold:ogy_section", "hold_apex:ogy_section")
    assert (r["a_only"], r["b_only"], r["verdict"]) == (0, 10, "b better")


def test_a_continuous_metric_is_compared_by_the_paired_bootstrap():
    r = compare(_cache(), "hold:ogy_section", "hold_apex:ogy_section", metric="apex_mean")
    assert r["diff"] == pytest.approx(0.1) and r["low"] == pytest.approx(0.1)
    assert r["verdict"] == "a better" and r["p"] == 0.0


def test_bad_requests_are_named():
    c = _cache()
    with pytest.raises(ValueError, match="CASE:CONTROLLER"):
        compare(c, "hold_apex", "hold:ogy_section")
    with pytest.raises(ValueError, match="unknown case"):
        find_cell(c, "nope", "ogy_section")
    with pytest.raises(KeyError, match="no cell of 'ppo'.*ogy_section"):
        find_cell(c, "hold", "ppo")
    with pytest.raises(KeyError, match="2 cells of 'best_constant'"):
        find_cell(c, "hold", "best_constant")
    c[f"v{CACHE_VERSION}/hold_apex/ogy_section/mismatch/K1/beating"] = _cell([1] * 40, [2.5] * 40)
    with pytest.raises(ValueError, match="different seeds"):
        compare(c, "hold_apex:ogy_section", "hold:ogy_section", condition="mismatch")
    with pytest.raises(ValueError, match="unknown metric"):
        compare(c, "hold_apex:ogy_section", "hold:ogy_section", metric="speed")


def test_the_command_prints_the_verdict_and_names_a_missing_cache(tmp_path, capsys):
    p = tmp_path / "cache.json"
    p.write_text(json.dumps(_cache()))
    assert main(["hold_apex:ogy_section", "hold:ogy_section", "--cache", str(p)]) == 0
    assert "McNemar 10:0" in capsys.readouterr().out
    assert main(["hold_apex:ogy_section", "hold:ogy_section", "--cache", str(p), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["a_only"] == 10
    with pytest.raises(SystemExit):
        main(["hold_apex:ogy_section", "hold:ogy_section", "--cache", str(tmp_path / "no.json")])
    assert "no benchmark cache" in capsys.readouterr().err
