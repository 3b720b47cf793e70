"""The period-2 hold-scan table policy (lce_jump_env.control.holdscan, agents.scan_table): the
settling test on the observation's apex heights, the phases of the controller, the folder's
checks, and (slow) that it lands more plants off the model than the table it builds on."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import lce_jump_env
from lce_jump_env.control.folder import ModelFolderError
from lce_jump_env.control.holdscan import (
    DEFAULTS,
    HoldScanLookahead,
    check_settings,
    settle_gap,
)
from lce_jump_env.control.policies import HoldScanTablePolicy
from lce_jump_env.plant import OBS_CENTER, OBS_SCALE

ROOT = Path(__file__).resolve().parent.parent
FOLDER = ROOT / "lce_jump_env" / "models" / "table_scan_period2_cycle"
BASE = ROOT / "lce_jump_env" / "models" / "table_period2_cycle"


def _obs(heights: list[list[float]], state: np.ndarray | None = None) -> np.ndarray:
    """Observations (n, 10) whose apex slots read ``heights`` (newest first) and whose state is
    the model's period-2 orbit point ``state`` (scaled observation columns 0 .. 5)."""
    h = np.asarray(heights, float)
    o = np.zeros((len(h), 10))
    if state is not None:
        o[:, :6] = state
    o[:, 6:10] = (h - OBS_CENTER[6]) / OBS_SCALE[6]
    return o


def test_settle_gap_reads_the_four_newest_apex_heights():
    o = _obs([[1.76, 3.21, 1.78, 3.20], [2.5, 2.5, 2.5, 2.5], [1.0, 2.0, 3.5, 4.0]])
    np.testing.assert_allclose(settle_gap(o), [0.02, 0.0, 2.5], atol=1e-6)
    o[0, 9] = 0.0  # a slot not filled yet (it reads the scaled centre): not settled
    assert settle_gap(o)[0] == np.inf
    with pytest.raises(ValueError, match="four apex heights"):
        settle_gap(np.zeros((2, 8)))


def test_the_settings_are_checked_and_named():
    assert check_settings({}, "x") == {**DEFAULTS, "holds": [float(v) for v in DEFAULTS["holds"]]}
    with pytest.raises(ModelFolderError, match="unknown settings"):
        check_settings({"release": 3}, "x")
    with pytest.raises(ModelFolderError, match="holds"):
        check_settings({"holds": [-0.8, 1.5]}, "x")
    with pytest.raises(ModelFolderError, match="holds"):
        check_settings({"holds": []}, "x")
    with pytest.raises(ModelFolderError, match="settle_tol"):
        check_settings({"settle_tol": 0.0}, "x")
    with pytest.raises(ModelFolderError, match="settle_beats"):
        check_settings({"settle_beats": 2.5}, "x")
    with pytest.raises(ModelFolderError, match="object"):
        check_settings([1, 2], "x")


@pytest.fixture(scope="module")
def policy() -> HoldScanTablePolicy:
    pol = lce_jump_env.load_policy("table_scan_period2_cycle")
    assert isinstance(pol, HoldScanTablePolicy) and pol.name == "table_scan"
    return pol


def test_the_folder_is_the_base_table_with_the_config_settings(policy):
    import yaml

    cfg = yaml.safe_load((ROOT / "configs" / "table_scan_period2_cycle.yaml").read_text())
    assert Path(cfg.pop("base")).name == BASE.name
    assert policy.settings == check_settings(cfg, "config")
    for f in ("table.npz", "best_value.pt"):
        assert (FOLDER / f).read_bytes() == (BASE / f).read_bytes()
    assert not policy.needs_simulator


def test_the_phases_hold_judge_and_move_on(policy):
    """Where the returns repeat every second beat the controller holds the first constant; it
    keeps holding while they settle; returns that do not settle within settle_beats move it to
    the next constant, after which it steers (the table's action) until released again."""
    s = {**policy.settings, "release_q": 0.0, "steer_beats": 1000, "near_after": 0}
    c = HoldScanLookahead(policy.table, policy._fvi, policy.hold_q, None, **s)
    c.reset([0, 1])
    far = np.array([0.5, 0.5, 1.0, 0.0, 1.0, 1.0])  # far from the orbit: the table steers
    settled = _obs([[1.76, 3.21, 1.76, 3.21], [1.0, 2.0, 3.5, 4.0]], far)
    a = c.act_batch(settled)[:, 0]
    assert a[0] == s["holds"][0] and c.holding.tolist() == [True, False]
    steer = c.choice(c.estimate(settled))[1]
    assert a[1] == policy._fvi.cands[steer]
    for _ in range(3 * s["settle_beats"]):  # row 0 stays settled: it keeps its constant
        a = c.act_batch(settled)[:, 0]
        assert a[0] == s["holds"][0]
    c.reset([0])
    c.act_batch(settled[:1])
    chaos = _obs([[1.0, 2.0, 3.5, 4.0]], far)
    # held for settle_beats decisions in all (the one that started the hold included)
    acts = [c.act_batch(chaos)[0, 0] for _ in range(s["settle_beats"])]
    assert acts[:-1] == [s["holds"][0]] * (s["settle_beats"] - 1)
    assert not c.holding[0] and c.which[0] == 1  # given up: the next constant, steering
    assert acts[-1] == policy._fvi.cands[c.choice(c.estimate(chaos))[0]]
    c.act_batch(settled[:1])  # settled again: it holds the second constant
    assert c.holding[0] and c.act_batch(settled[:1])[0, 0] == s["holds"][1]


def test_repeating_returns_release_only_after_near_after_decisions_of_steering(policy):
    s = {**policy.settings, "release_q": 0.0, "steer_beats": 1000, "near_after": 5}
    c = HoldScanLookahead(policy.table, policy._fvi, policy.hold_q, None, **s)
    c.reset([0])
    o = _obs([[1.76, 3.21, 1.76, 3.21]], np.array([0.5, 0.5, 1.0, 0.0, 1.0, 1.0]))
    held = [bool(c.act_batch(o) is not None and c.holding[0]) for _ in range(7)]
    assert held == [False] * 5 + [True] * 2


def test_near_the_models_orbit_a_hold_is_never_given_up(policy):
    """Within release_q of the model's orbit the held constant is kept whatever the returns
    show (on the model the constant brings them back), away from it it is given up."""
    for release_q, kept in ((1e9, True), (0.0, False)):
        s = {**policy.settings, "release_q": release_q, "steer_beats": 1, "near_after": 0}
        c = HoldScanLookahead(policy.table, policy._fvi, policy.hold_q, None, **s)
        c.reset([0])
        o = _obs([[1.0, 2.0, 3.5, 4.0]], np.array([0.5, 0.5, 1.0, 0.0, 1.0, 1.0]))
        for _ in range(s["settle_beats"] + 3):
            c.act_batch(o)
        assert (c.which[0] == 0) == kept


def test_a_controller_refuses_a_batch_it_was_not_reset_for(policy):
    c = policy.batch(2)
    c.reset([0, 1])
    with pytest.raises(RuntimeError, match="reset"):
        c.act_batch(np.zeros((3, 10)))


def test_a_folder_with_a_bad_hold_scan_block_is_refused(tmp_path):
    d = tmp_path / "table_scan_period2_cycle"
    shutil.copytree(FOLDER, d)
    m = json.loads((d / "model.json").read_text())
    m["hold_scan"]["holds"] = [-0.8, "dark"]
    (d / "model.json").write_text(json.dumps(m))
    with pytest.raises(ModelFolderError, match="holds"):
        lce_jump_env.load_policy(d)
    m["hold_scan"] = "yes"
    (d / "model.json").write_text(json.dumps(m))
    with pytest.raises(ModelFolderError, match="hold_scan must be an object"):
        lce_jump_env.load_policy(d)


def test_the_build_writes_the_folder_and_refuses_a_base_that_is_not_a_table(tmp_path):
    from agents import scan_table

    out = scan_table.export({"base": str(BASE), "settle_beats": 16}, tmp_path / "m", "cmd")
    pol = lce_jump_env.load_policy(out)
    assert isinstance(pol, HoldScanTablePolicy) and pol.settings["settle_beats"] == 16
    meta = json.loads((out / "meta.json").read_text())
    assert meta["commands"][-1] == "cmd" and meta["status"] == "finished"
    with pytest.raises(FileNotFoundError, match="agents.tabulate"):
        scan_table.export({"base": str(tmp_path)}, tmp_path / "n")
    with pytest.raises(ModelFolderError, match="unknown settings"):
        scan_table.export({"base": str(BASE), "hold": 1}, tmp_path / "n")


@pytest.mark.slow
def test_it_lands_more_plus_minus_2_percent_plants_than_the_table_it_builds_on(policy):
    """On 32 selection plants drawn +-2 % off the model (seeds 50000 ..), paired: the hold-scan
    policy lands more of them than the base table (which steers toward the model's orbit), and
    its successes are genuine period 2 (not a period-1 orbit)."""
    from agents.scan_table import _episodes

    seeds = list(range(50000, 50032))
    kw = {"param_jitter": 0.02}
    s, g = _episodes(policy.batch(32), seeds, kw)
    base = lce_jump_env.load_policy(BASE)
    b, _ = _episodes(base.batch(32), seeds, kw)
    assert int(s.sum()) >= int(b.sum()) + 4, (int(s.sum()), int(b.sum()))
    assert g.sum() >= 0.9 * s.sum()
