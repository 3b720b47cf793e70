"""The lce-jump command line: simulate and bench (other subcommands are tested with their modules)."""

import json

import numpy as np
import pytest

from lce_jump_env.cli import main, parse_sets, CLIError


def test_simulate_summary_detects_a_period(capsys, orbit47):
    s = ",".join(f"{v:.17g}" for v in orbit47.state)
    assert main(["simulate", "--set", "I=0.47", "--t-end", "200", "--state0", s]) == 0
    out = capsys.readouterr().out
    assert "period 2: apex heights" in out
    for h in orbit47.apex_heights:
        assert f"{h:.5f}" in out


def test_simulate_json_has_apexes_after_the_transient(capsys):
    assert main(["simulate", "--set", "I=0.51", "--t-end", "300", "--transient", "100", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    t, h = np.array(d["apex_times"]), np.array(d["apex_heights"])
    assert t.size == h.size > 20 and t.min() >= 100.0
    assert d["params"]["I"] == 0.51 and d["method"] == "event"
    assert d["period"] is None or isinstance(d["period"], int)


def test_simulate_rk4_method_and_plot(tmp_path, capsys):
    out = tmp_path / "th.png"
    assert main(["simulate", "--method", "rk4", "--dt", "1e-3", "--t-end", "20", "--plot", str(out)]) == 0
    assert out.stat().st_size > 10_000
    assert "rk4" in capsys.readouterr().out


@pytest.mark.parametrize("argv,msg", [
    (["simulate", "--set", "foo=1"], "unknown parameter 'foo'"),
    (["simulate", "--set", "E=-3"], "BalloonParams.E"),
    (["simulate", "--set", "I"], "NAME=VALUE"),
    (["simulate", "--set", "I=abc"], "not a number"),
    (["simulate", "--state0", "1,2,3"], "5 numbers"),
    (["simulate", "--state0", "1.5,0,1,0,1.5"], "phi"),
    (["simulate", "--t-end", "10", "--transient", "20"], "--transient"),
])
def test_simulate_bad_input_is_a_clear_error(argv, msg, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert msg in err and "Traceback" not in err


def test_parse_sets_accepts_commas_and_repeats():
    assert parse_sets(["I=0.47,C0=0.39", "E=2e4"]) == {"I": 0.47, "C0": 0.39, "E": 20000.0}
    with pytest.raises(CLIError):
        parse_sets(["R_p:1"])


def test_bench_quick_prints_its_tables(capsys, tmp_path):
    j = tmp_path / "b.json"
    assert main(["bench", "--quick", "--repeats", "1", "--json", str(j)]) == 0
    out = capsys.readouterr().out
    for title in ("RK4 cost per step", "Methods at I = 0.47", "speed-accuracy", "Batch of"):
        assert title in out
    d = json.loads(j.read_text())
    assert d["rk4"]["err_t50"] > 1e-3 > 1e-5 > d["event"]["err_t50"]
    assert len(d["tolerance_curve"]) == 7
    # the documented fast setting (simulate.EVENT_RTOL_FAST) stays within the 1e-5 target
    assert d["rk4"]["err_t50"] > 1e-5 > d["event_fast"]["err_t50"]
