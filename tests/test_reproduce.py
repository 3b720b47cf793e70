"""The reproduction: the paper's statements as data, the verdict rules, regime tests at the
paper's points (slow), and an end-to-end smoke run of ``lce-jump reproduce --quick`` (slow)."""

import json
import re

import numpy as np
import pytest

import lce_jump_env as L
from lce_jump_env import analysis as an
from lce_jump_env.report import reproduction as ac
from lce_jump_env.analysis import sweeps as sw
from lce_jump_env.cli import main

#: A state on the period-2 orbit of I = 0.47 with apex heights 1.7557 / 3.2110 (at its upper
#: apex), the orbit the paper's Fig. 3a shows; found once by an ensemble run.
P2_STATE_047 = (3.2110480473795, 0.0, 0.8022468156011, -0.0943144310038, 0.1088675312113)

ISSUE_RANGES = {"I": (0.45, 0.55), "C0": (0.35, 0.45), "V_L": (0.7, 0.9),
                "P_ext": (0.15, 0.31), "beta": (0.03, 0.15), "n1": (0.57, 0.61),
                "rho_L": (0.9, 1.3), "alpha": (0.07, 0.11), "E": (5000.0, 25000.0),
                "g": (0.6, 1.0), "R_p": (0.6, 1.0)}


@pytest.mark.nojit
def test_paper_statements_cover_every_parameter():
    diag = {fig: (param, a, b) for fig, param, a, b in ac.PAPER_DIAGRAMS}
    stated = {param: (a, b) for fig, (param, a, b) in diag.items() if fig != "27b"}
    assert stated == ISSUE_RANGES
    assert diag["27b"] == ("R_p", 1.05, 1.2)
    assert {p for _, p, *_ in ac.PAPER_EXAMPLES} == set(L.PARAM_NAMES)
    assert [f for f, *_ in ac.PAPER_EXAMPLES] == [3] + list(range(6, 27, 2))
    for fig, kind, a, b, _ in ac.PAPER_CLAIMS:
        param, lo, hi = diag[fig]
        assert kind in ("periodic", "chaotic", "switching")
        assert lo <= a < b <= hi
    for _, param, vp, vc, npts in ac.PAPER_EXAMPLES:
        L.BalloonParams(**{param: vp})
        L.BalloonParams(**{param: vc})
        assert npts in (None, 2, 4)
    assert sw.PAPER_RANGES == ISSUE_RANGES


def fake_result(kinds, values=None):
    values = np.linspace(0.0, 1.0, len(kinds)) if values is None else np.asarray(values)
    runs = [[sw.RunSummary(an.Regime(k, period=2 if k == "periodic" else 0), np.zeros(5),
                           np.empty((0, 2)), np.empty(0))] for k in kinds]
    return sw.BifurcationResult("I", values, runs, L.BalloonParams(), sw.SweepSettings(), 1,
                                1e-9, False)


@pytest.mark.nojit
def test_claim_verdicts():
    per, cha = "periodic", "chaotic"
    res = fake_result([per] * 9 + [cha])
    assert ac._Reproduction._claim(res, "periodic", 0, 1)["verdict"] == "agrees"
    assert ac._Reproduction._claim(res, "chaotic", 0, 1)["verdict"] == "differs"
    res = fake_result([per, cha] * 5)
    c = ac._Reproduction._claim(res, "switching", 0, 1)
    assert c["verdict"] == "agrees" and c["switches"] == 9
    assert ac._Reproduction._claim(res, "periodic", 0, 1)["verdict"] == "partly"
    res = fake_result([per] * 5 + [cha] * 5)  # one boundary: not "switching"
    assert ac._Reproduction._claim(res, "switching", 0, 1)["verdict"] == "differs"
    res = fake_result(["rest"] * 10)
    s = ac._Reproduction._claim(res, "switching", 0, 1)
    assert s["verdict"] == "differs" and s["rest"] == 1.0


@pytest.mark.nojit
def test_example_verdicts():
    def runs(*regs):
        return [sw.RunSummary(g, np.zeros(5), np.empty((0, 2)), np.empty(0)) for g in regs]

    p2 = an.Regime("periodic", 2, 2, np.zeros((2, 2)), np.array([1.7, 3.2]), 6.8)
    p8 = an.Regime("periodic", 8, 8, np.zeros((8, 2)), np.arange(8.0) + 1, 27.0)
    ch = an.Regime("chaotic")
    rest = an.Regime("rest")
    lam = an.LyapunovResult(0.1, 0.01, 100, 100.0, 1e-7, "x")
    rep = ac._Reproduction.__new__(ac._Reproduction)
    ex = dict(ens=runs(p2, p2, p2, ch), ens_tight=runs(p2, p2, ch, ch), lam=lam, K=0.99)
    assert rep._example_verdict(ex, "periodic", 2)[0] == "agrees"
    assert rep._example_verdict(ex, "chaotic", None)[0] == "partly"
    ex = dict(ens=runs(p8, ch), ens_tight=runs(p8, p8), lam=lam, K=0.1)
    v, why, *_ = rep._example_verdict(ex, "periodic", 2)
    assert v == "partly" and "8 distinct heights" in why
    ex = dict(ens=runs(rest, rest), ens_tight=runs(rest, rest), lam=lam, K=float("nan"))
    v, why, *_ = rep._example_verdict(ex, "chaotic", None)
    assert v == "differs" and "rest" in why


# ---------------------------------------------------------------------------------------------
# regime tests at the paper's points
# ---------------------------------------------------------------------------------------------
ST = sw.SweepSettings(t_end=3000.0, transient=1500.0)
ST_TIGHT = sw.SweepSettings(t_end=3000.0, transient=1500.0, rtol=1e-12, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("st", [ST, ST_TIGHT], ids=["rtol1e-10", "rtol1e-12"])
def test_i051_is_chaotic_at_both_tolerances(st):
    ens = sw.ensemble(L.BalloonParams(I=0.51), starts=8, settings=st)
    assert ens.kind_fractions().get("chaotic", 0.0) >= 7 / 8
    lam = an.conditional_lyapunov(L.BalloonParams(I=0.51), t_end=3000.0, transient=1000.0,
                                  rtol=st.rtol, atol=st.atol)
    assert lam.exponent - 3 * lam.stderr > 0


@pytest.mark.slow
@pytest.mark.parametrize("param, value, period, heights", [
    ("V_L", 0.7, 2, 2), ("P_ext", 0.2, 2, 2), ("g", 0.95, 2, 2), ("alpha", 0.11, 2, 2),
    ("beta", 0.15, 4, 4),
])
def test_paper_periodic_points(param, value, period, heights):
    for st in (ST, ST_TIGHT):
        ens = sw.ensemble(L.BalloonParams(**{param: value}), starts=8, settings=st)
        regs = [r.regime for r in ens.runs]
        assert all(g.kind == "periodic" and g.period == period for g in regs)
        assert all(g.distinct_heights == heights for g in regs)
        assert len(ens.catalogue.regimes) == 1  # one attractor, whatever the tolerance


@pytest.mark.slow
def test_i047_is_multistable_and_has_the_papers_orbit():
    ens = sw.ensemble(L.BalloonParams(I=0.47), starts=16, settings=ST)
    periodic = [g for g in ens.catalogue.regimes if g.kind == "periodic"]
    assert len(ens.catalogue.regimes) >= 2
    tr = L.simulate(L.BalloonParams(I=0.47), 600.0, state0=P2_STATE_047, events_only=True,
                    transient=300.0)
    p2 = an.classify_trajectory(tr)
    assert p2.kind == "periodic" and p2.period == 2 and p2.distinct_heights == 2
    assert sorted(p2.apex_heights) == pytest.approx([1.7557, 3.2110], abs=1e-4)
    assert periodic  # the ensemble finds periodic orbits too


@pytest.mark.slow
def test_fig4_energy_on_the_period_two_orbit():
    p = L.BalloonParams(I=0.47)
    ww = an.orbit_window_work(p, P2_STATE_047, 6.7898, 14.0)
    dist = np.min(np.maximum(np.abs(ww["hertz"] - 0.53), np.abs(ww["damping"] - 0.53)))
    assert dist < 0.01  # the paper's 0.53 = 0.53 is a 14-unit window of this orbit
    reg, cyc = an.cycle_work(p, P2_STATE_047, t_settle=100.0, t_record=200.0)
    assert cyc.hertz_work == pytest.approx(cyc.damping_work, rel=1e-6)


@pytest.mark.slow
def test_n1_057_rests_from_default_start_but_beats_by_continuation():
    rest = sw.ensemble(L.BalloonParams(n1=0.57), starts=2, settings=ST)
    assert all(r.regime.kind == "rest" for r in rest.runs)
    res = sw.bifurcation("n1", [0.6, 0.59, 0.58, 0.57], continuation=True, settings=ST,
                         progress=False)
    assert res.runs[-1][0].regime.kind in ("chaotic", "periodic")


# ---------------------------------------------------------------------------------------------
# the command end to end
# ---------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_reproduce_quick_end_to_end(tmp_path, capsys):
    out = tmp_path / "figs"
    rc = main(["reproduce", "--quick", "-o", str(out), "--report", str(tmp_path / "r.md"),
               "--cache", str(tmp_path / "cache"), "--no-progress"])
    assert rc == 0
    text = (tmp_path / "r.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    pngs = sorted(f"figs/{p.name}" for p in out.glob("*.png"))
    assert sorted(links) == pngs and len(pngs) >= 30  # every figure written is shown
    for link in links:
        assert (tmp_path / link).stat().st_size < 150_000
    for fig in [3] + list(range(6, 27, 2)):
        assert f"| {fig} |" in text
    for fig, *_ in ac.PAPER_CLAIMS:
        assert f"| {fig} |" in text
    assert "## Speed" in text and "agree" in text
    assert "/work/" not in text and "/tmp/" not in text  # no machine paths
    data = json.loads((out / "reproduction.json").read_text())
    assert len(data["examples"]) == 24


@pytest.mark.nojit
@pytest.mark.parametrize("template, code", [("reproduction.md", ("writer.py", "reproduction.py")),
                                            ("transients.md", ("transients.py",))])
def test_the_report_templates_are_package_data_and_every_block_is_used(template, code):
    import tomllib
    from pathlib import Path

    from lce_jump_env.report import common, writer

    root = Path(writer.__file__).parent
    text = (root / "templates" / template).read_text()
    names = re.findall(r"^<!-- @(\w+) -->$", text, flags=re.MULTILINE)
    assert len(names) == len(set(names)), "a block name is repeated"
    assert set(common.template_blocks(template)) == set(names)
    source = "".join((root / f).read_text() for f in code)
    unused = [n for n in names if f'"{n}"' not in source]
    assert not unused, f"template blocks no code renders: {unused}"
    assert not re.search(r" $", text, flags=re.MULTILINE), "trailing spaces (an editor drops them)"
    cfg = tomllib.loads((root.parent.parent / "pyproject.toml").read_text())
    assert "templates/*.md" in cfg["tool"]["setuptools"]["package-data"]["lce_jump_env.report"]
    # a block with its fields filled: the layout is the template's, the numbers the code's
    assert writer.render("share_", a="50%", b="25%") == "50% / 25%"
    assert writer.render("verdict_npts_", npts=2) == ", 2 heights"
