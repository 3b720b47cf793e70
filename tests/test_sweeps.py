"""Sweeps: the block runner, bifurcation diagrams (cache, resume, interruption, continuation),
ensembles, basin and regime maps, and their commands."""

import json

import numpy as np
import pytest

import lce_jump_env as L
from lce_jump_env import analysis as an
from lce_jump_env.analysis import runs as runs_mod
from lce_jump_env.analysis import sweeps as sw
from lce_jump_env.cli import main

SHORT = sw.SweepSettings(t_end=800.0, transient=400.0, keep=50)


@pytest.mark.nojit
def test_perturbed_starts():
    S = sw.perturbed_starts(5, eps=1e-9, seed=1)
    base = np.array(L.DEFAULT_STATE0)
    assert np.array_equal(S[0], base)
    assert np.all(np.abs(S[1:, 0] - base[0]) < 1e-8) and np.all(S[1:, 0] != base[0])
    assert np.array_equal(S[:, 1:], np.repeat(base[None, 1:], 5, axis=0))


@pytest.mark.nojit
def test_settings_validation():
    with pytest.raises(ValueError):
        sw.SweepSettings(t_end=100.0, transient=100.0)
    with pytest.raises(ValueError):
        sw.SweepSettings(rtol=0.0)


def test_run_many_matches_simulate():
    p = L.BalloonParams(P_ext=0.2)  # a robust period-2 point
    runs = sw.run_many(p.as_array()[None], np.array([L.DEFAULT_STATE0]), SHORT)
    tr = L.simulate(p, SHORT.t_end, events_only=True, transient=SHORT.transient)
    ref = an.classify_trajectory(tr)
    got = runs[0].regime
    assert got.kind == ref.kind == "periodic" and got.period == ref.period
    assert np.allclose(np.sort(got.apex_heights), np.sort(ref.apex_heights), atol=1e-8)
    assert np.allclose(runs[0].final_state, tr.final_state, atol=1e-6)


def test_run_many_rest_is_classified():
    p = L.BalloonParams(n1=0.57)  # the beating dies from the default start
    runs = sw.run_many(p.as_array()[None], np.array([L.DEFAULT_STATE0]), SHORT)
    assert runs[0].regime.kind == "rest"


def test_bifurcation_cache_resume_and_interrupt(tmp_path, monkeypatch):
    values = np.linspace(0.46, 0.5, 4)
    res = sw.bifurcation("I", values, settings=SHORT, cache_dir=tmp_path, progress=False,
                         block_rows=2)
    assert res.values.size == 4 and not res.interrupted and res.n_cached == 0
    again = sw.bifurcation("I", values, settings=SHORT, cache_dir=tmp_path, resume=True,
                           progress=False)
    assert again.n_cached == 4
    assert [r[0].regime.label for r in again.runs] == [r[0].regime.label for r in res.runs]
    assert np.allclose(again.runs[2][0].apex_tail, res.runs[2][0].apex_tail)
    # an interruption after the first block keeps what was finished, and --resume completes it
    real = runs_mod._integrate_rows
    calls = {"n": 0}

    def flaky(P, S, st):
        calls["n"] += 1
        if calls["n"] > 1:
            raise KeyboardInterrupt
        return real(P, S, st)

    other = tmp_path / "other"
    monkeypatch.setattr(runs_mod, "_integrate_rows", flaky)
    part = sw.bifurcation("I", values, settings=SHORT, cache_dir=other, progress=False,
                          block_rows=2)
    assert part.interrupted and part.values.size == 2
    monkeypatch.setattr(runs_mod, "_integrate_rows", real)
    done = sw.bifurcation("I", values, settings=SHORT, cache_dir=other, resume=True,
                          progress=False, block_rows=2)
    assert not done.interrupted and done.n_cached == 2 and done.values.size == 4


def test_bifurcation_continuation_carries_state(monkeypatch):
    seen = []
    real = runs_mod._integrate_rows

    def spy(P, S, st):
        seen.append(S.copy())
        return real(P, S, st)

    monkeypatch.setattr(runs_mod, "_integrate_rows", spy)
    res = sw.bifurcation("n1", [0.59, 0.58], continuation=True, settings=SHORT, progress=False)
    assert np.array_equal(seen[0][0], np.array(L.DEFAULT_STATE0))
    assert np.allclose(seen[1][0], res.runs[0][0].final_state)


def test_bifurcation_ensemble_and_summaries():
    res = sw.bifurcation("I", [0.47, 0.51], starts=4, settings=SHORT, progress=False)
    assert res.kinds().shape == (2, 4)
    for i in range(2):
        assert sum(res.fractions(i).values()) == pytest.approx(1.0)
    s = res.interval_summary(0.5, 0.52)
    assert s["n_values"] == 1 and s["n_runs"] == 4
    assert sum(s[k] for k in an.REGIME_KINDS) == pytest.approx(1.0)
    data = json.loads(json.dumps(res.to_json(), default=float))
    assert len(data["runs"]) == 2 and len(data["runs"][0]) == 4
    with pytest.raises(ValueError):
        sw.bifurcation("nope", [1.0])
    with pytest.raises(ValueError):
        sw.bifurcation("I", [0.5], starts=0)


def test_ensemble_catalogue():
    ens = sw.ensemble(L.BalloonParams(I=0.47), starts=6, settings=SHORT)
    fr = ens.fractions()
    assert sum(f for _, f, _ in fr) == pytest.approx(1.0)
    assert len(ens.which) == 6 and ens.which.max() < len(ens.catalogue.regimes)


def test_basin_and_regime_maps(tmp_path):
    st = sw.SweepSettings(t_end=600.0, transient=300.0, keep=10)
    b = sw.basin_map(L.BalloonParams(I=0.47), [1.5, 2.5], [1.0, 1.115, 1.3], settings=st,
                     progress=False)
    assert b.which.shape == (2, 3) and np.all(b.which >= 0)
    # at the dark equilibrium radius the beating never starts
    rest = [i for i, g in enumerate(b.catalogue.regimes) if g.kind == "rest"]
    assert b.which[0, 1] in rest
    m = sw.regime_map("I", [0.46, 0.52], "C0", [0.38, 0.42], settings=st, cache_dir=tmp_path,
                      progress=False)
    assert m.kind.shape == (2, 2) and np.all(m.kind != "")
    assert np.all((m.period > 0) == (m.kind == "periodic"))
    with pytest.raises(ValueError):
        sw.regime_map("I", [0.5], "I", [0.5])


def test_regime_map_with_starts_per_cell(tmp_path):
    """Several starts per cell: the first is the one-start map's run (same kind, period,
    jumps), every start equals run_many on the same perturbed starts, and the cells whose
    starts disagree are the multistable ones; the cache resumes it."""
    st = sw.SweepSettings(t_end=600.0, transient=300.0, keep=10)
    one = sw.regime_map("I", [0.46, 0.52], "C0", [0.38, 0.42], settings=st, progress=False)
    m = sw.regime_map("I", [0.46, 0.52], "C0", [0.38, 0.42], settings=st, progress=False,
                      starts=3, eps=1e-3, cache_dir=tmp_path)
    assert np.array_equal(m.kind, one.kind) and np.array_equal(m.period, one.period)
    assert not one.multistable.any() and m.labels.shape == (2, 2, 3)
    b = L.BalloonParams()
    P = np.array([b.replace(I=0.52, C0=0.42).as_array()] * 3)
    runs = sw.run_many(P, sw.perturbed_starts(3, None, 1e-3), st)
    assert list(m.labels[1, 1]) == [r.regime.label for r in runs]
    assert np.array_equal(m.multistable, [[len(set(c)) > 1 for c in row] for row in m.labels])
    again = sw.regime_map("I", [0.46, 0.52], "C0", [0.38, 0.42], settings=st, progress=False,
                          starts=3, eps=1e-3, cache_dir=tmp_path, resume=True)
    assert np.array_equal(again.labels, m.labels)
    for bad in (0, 1.5):
        with pytest.raises((ValueError, TypeError), match="starts"):
            sw.regime_map("I", [0.5], "C0", [0.4], starts=bad)


# ---------------------------------------------------------------------------------------------
# the commands
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv, needle", [
    (["bifurcation", "--param", "Q", "--start", "0", "--stop", "1"], "unknown parameter 'Q'"),
    (["bifurcation", "--param", "I", "--start", "0.5", "--stop", "0.4"], "--start < --stop"),
    (["bifurcation", "--param", "I", "--start", "0.4", "--stop", "0.5", "--num", "0"], "--num"),
    (["bifurcation", "--param", "I", "--start", "0.4", "--stop", "0.5", "--transient", "9000"],
     "--transient"),
    (["bifurcation", "--param", "C0", "--start", "0.5", "--stop", "1.5"], "C0"),
    (["energy", "--window", "10", "5"], "--window"),
    (["energy", "--window", "-1", "5"], "--window"),
    (["regime-map", "--x", "I", "0.4", "0.5", "2", "--y", "I", "0.4", "0.5", "2"], "different"),
    (["regime-map", "--x", "I", "0.4", "0.5", "2", "--y", "C0", "0.4", "0.5", "2", "--starts", "0"],
     "starts"),
    (["basin", "--y0", "2", "1", "3"], "--y0"),
])
def test_command_errors(argv, needle, capsys):
    assert main(argv) == 2
    assert needle in capsys.readouterr().err


def test_bifurcation_command_writes_outputs(tmp_path, capsys):
    fig = tmp_path / "b.png"
    js = tmp_path / "b.json"
    rc = main(["bifurcation", "--param", "I", "--start", "0.46", "--stop", "0.52", "--num", "3",
               "--t-end", "800", "--transient", "400", "--starts", "2", "-o", str(fig),
               "--json", str(js), "--cache", str(tmp_path / "c"), "--no-progress"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "3 value(s) x 2 start(s)" in out and "regimes over all runs" in out
    assert fig.stat().st_size > 1000
    data = json.loads(js.read_text())
    assert data["param"] == "I" and len(data["values"]) == 3 and len(data["runs"][0]) == 2


def test_energy_command_json(capsys):
    rc = main(["energy", "--set", "I=0.47", "--window", "300", "314", "--json",
               "--t-settle", "300"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["hertz_work"] > 0 and d["damping_work"] > 0
    assert d["hertz_work"] - d["damping_work"] == pytest.approx(d["delta_energy"], abs=1e-6)
    assert d["orbit"]["regime"]["kind"] in an.REGIME_KINDS
    if d["orbit"]["cycle"] is not None:
        c = d["orbit"]["cycle"]
        assert c["hertz_work"] == pytest.approx(c["damping_work"], rel=1e-5)


def test_stopping_converged_runs_changes_no_result():
    import dataclasses

    st_on = sw.SweepSettings(t_end=2500.0, transient=1500.0, keep=40)
    st_off = dataclasses.replace(st_on, stop_converged=False)
    P = np.array([L.BalloonParams(**kw).as_array() for kw in
                  (dict(V_L=0.7), dict(beta=0.15), dict(P_ext=0.2), dict(n1=0.57))])
    S = np.repeat(np.array([L.DEFAULT_STATE0]), P.shape[0], axis=0)
    on = sw.run_many(P, S, st_on)
    off = sw.run_many(P, S, st_off)
    for a, b in zip(on, off):
        assert a.regime.label == b.regime.label
        if a.regime.kind == "periodic":
            assert np.allclose(np.sort(a.regime.apex_heights), np.sort(b.regime.apex_heights),
                               atol=1e-7)
            assert np.allclose(a.apex_tail, b.apex_tail, atol=1e-7)
            assert a.apex_tail.size == b.apex_tail.size
            assert a.regime.cycle_time == pytest.approx(b.regime.cycle_time, rel=1e-9)
    assert on[3].regime.kind == "rest"


def test_dynamic_row_scheduling_equals_the_prange_kernel():
    """The local path's threads draining slices of rows (batch_integrate_nogil) give what the
    prange kernel gives, bit for bit, whatever the number of threads."""
    import numba

    from lce_jump_env import physics as ph
    from lce_jump_env.params import BalloonParams
    from lce_jump_env.analysis.runs import _MASK, SweepSettings, _advance

    st = SweepSettings(t_end=400.0, transient=0.0)
    P = np.array([BalloonParams(I=v).as_array() for v in np.linspace(0.45, 0.55, 13)])
    S0 = np.repeat(np.array([[1.5, 0.0, 1.0, 0.0, 0.0]]), 13, axis=0)
    S0[:, 0] += np.linspace(0, 0.3, 13)

    def run(kernel):
        S = S0.copy()
        M, T, H = ph.initial_modes(S, P), np.zeros(13), np.full(13, 1e-3)
        EV, N, STATUS = np.zeros((13, 700, ph.N_EV_COLS)), np.zeros(13, np.int64), np.zeros(13, np.int64)
        kernel(S, M, T, np.full(13, 400.0), H, P, EV, N, STATUS, np.zeros(13))
        return S, T, H, EV, N, STATUS

    ref = run(lambda S, M, T, TE, H, P, EV, N, ST, R: ph.batch_integrate(
        S, M, T, TE, H, P, st.rtol, st.atol, st.h_max, EV, N, ST, R, _MASK, 10**7, -1))
    old = numba.get_num_threads()
    try:
        for threads in sorted({1, old}):
            numba.set_num_threads(threads)
            got = run(lambda S, M, T, TE, H, P, EV, N, ST, R: _advance(
                S, M, T, TE, H, P, st, EV, N, ST, R, 10**7))
            for a, b in zip(ref, got):
                assert np.array_equal(a, b)
    finally:
        numba.set_num_threads(old)
    assert ref[4].min() > 0  # every row recorded events
