"""The faster model-based trainers against the code they replaced (issue 28), on fixed seeds.

fvi's fit keeps its arithmetic: the successors' features are computed once per fit and only the
simulated beats are evaluated, in other chunks; the weights after a fit equal those of the
reference (the fit as it was, :func:`agents.lib.valuefit.reference_fit`) bit for bit, at one
torch thread and at two, and so does a whole run of ``agents.fvi.train``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env  # noqa: F401  (registers the envs)

torch = pytest.importorskip("torch")

from agents import fvi
from agents.lib import valuefit
from lce_jump_env.control import lookahead
from lce_jump_env.control.lookahead import OneBeat, OrbitReward, value_net

APEX = {"decision": "apex"}


@pytest.fixture(scope="module")
def beats():
    """``(model, X, Xn, ok)``: 400 states near the apex orbit and their 21 successors each, with
    the failed beats a real run meets stood in for by 5 % of them made to fail (NaN)."""
    env_id = "LCEBalloonJumpCycle-v0"
    model = {**lookahead.lqr_cost(env_id, APEX), "gamma": 0.95}
    snap = fvi._near_orbit(env_id, np.asarray(model["x_star"]), 400, 7, APEX)
    venv = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point", **APEX)
    config = lookahead.plant_for_fvi(venv).config
    venv.close()
    beat = OneBeat(config, np.linspace(-1, 1, 21).astype(np.float32))
    X = snap["S"][:, beat.cols].copy()
    model["scale"] = X.std(axis=0).tolist()
    Xn, ok = beat(snap)
    bad = np.random.default_rng(3).random(ok.shape) < 0.05
    Xn[bad], ok = np.nan, ok & ~bad
    return model, X, Xn, ok


def _cfg(**kw):
    return fvi.FVIConfig(**{"epochs": 2, "batch_size": 256, **kw})


def _fit(fit, beats, threads, hidden=256, iters=2):
    model, X, Xn, ok = beats
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        torch.manual_seed(0)
        net = value_net(hidden)
        gen = torch.Generator().manual_seed(0)
        loss = fit(net, OrbitReward(model), X, Xn, ok, _cfg(), iters, gen)
    finally:
        torch.set_num_threads(before)
    return loss, [p.detach().clone() for p in net.parameters()], gen.get_state()


def test_successor_values_are_predict_value_row_for_row(beats, monkeypatch):
    model, _, Xn, ok = beats
    rew = OrbitReward(model)
    torch.manual_seed(1)
    net = value_net(64)
    monkeypatch.setattr(valuefit, "_CHUNK", 1000)  # 8,400 rows: 9 chunks, the last short
    new = valuefit.successor_values(net, valuefit.successor_features(rew, Xn, ok), ok)
    ref = lookahead.predict_value(net, rew, Xn)
    assert ok.sum() < ok.size and new.dtype == ref.dtype == np.float32
    assert np.array_equal(new[ok], ref[ok])
    assert (new[~ok] == 0).all() and np.isnan(ref[~ok]).all()  # failed beats are never read


@pytest.mark.parametrize("threads, threads_before", [
    (1, 1), pytest.param(1, 2, marks=pytest.mark.slow)])  # 2: the threads agents.fvi had
def test_the_fit_gives_the_reference_weights_bit_for_bit(beats, threads, threads_before):
    loss, w, g = _fit(valuefit.fit_value, beats, threads)
    loss0, w0, g0 = _fit(valuefit.reference_fit, beats, threads_before)
    assert loss == loss0 and torch.equal(g, g0)
    assert all(torch.equal(a, b) for a, b in zip(w, w0))
    # the data matter: another sweep count gives other weights (the comparison can fail)
    _, w1, _ = _fit(valuefit.fit_value, beats, threads, iters=1)
    assert not all(torch.equal(a, b) for a, b in zip(w, w1))


@pytest.mark.slow
def test_a_run_is_the_run_of_the_reference_fit_bit_for_bit(tmp_path, monkeypatch):
    tiny = {"n_random_envs": 4, "n_near": 200, "iters_first": 3, "iters": 2, "epochs": 2,
            "eval_episodes": 2, "n_policy_envs": 2, "hidden": 32, "batch_size": 128,
            "env_kwargs": APEX}
    fvi.train(fvi.FVIConfig(rounds=2, **tiny), tmp_path / "new", progress=False)
    monkeypatch.setattr(fvi, "fit_value", valuefit.reference_fit)
    fvi.train(fvi.FVIConfig(rounds=2, **tiny), tmp_path / "ref", progress=False)
    for f in ("value.pt", "best_value.pt"):
        a = torch.load(tmp_path / "new" / f, weights_only=True)
        b = torch.load(tmp_path / "ref" / f, weights_only=True)
        assert all(torch.equal(a[k], b[k]) for k in b), f
    with np.load(tmp_path / "new" / "data.npz") as a, np.load(tmp_path / "ref" / "data.npz") as b:
        assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in ("X", "Xn", "ok"))


def test_train_cost_refuses_bad_numbers_and_prints_its_table(capsys):
    from agents import train_cost

    with pytest.raises(SystemExit):
        train_cost.main(["--states", "0"])
    assert "--states must be at least 1" in capsys.readouterr().err
    rows = [{"phase": "successors", "new": 1.0, "new_cpu": 0.5},
            {"phase": "fit", "ref": 6.0, "new": 2.0, "ref_cpu": 9.0, "new_cpu": 3.0, "same": True}]
    lines = train_cost.table(rows)
    assert lines[2].startswith("| successors | (same code) | 1.00 |")
    assert lines[3] == "| fit | 6.00 | 2.00 | 3.0x | 9.00 | 3.00 | 3.0x | yes |"
    assert "NO" in train_cost.table([{**rows[1], "same": False}])[2]


def test_train_cost_measures_every_phase_on_a_small_case():
    from agents import train_cost

    rows = train_cost.measure(states=24, sweeps=1, hidden=16, repeats=1, episodes=1)
    assert [r["phase"] for r in rows] == ["successors", "fit, before at 2 threads",
                                          "fit, before at 1 thread", "evaluation"]
    assert rows[1]["same"] is True and all(r["new"] > 0 and r["new_cpu"] >= 0 for r in rows)
    assert rows[1]["new"] == rows[2]["new"]  # the same runs of the new fit
