"""Every shipped model folder has its model card, and the card is what its records give."""

from __future__ import annotations

from pathlib import Path

import pytest

from lce_jump_env.control.policies import MODELS

pytest.importorskip("torch")
from agents import cards  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def test_every_shipped_model_has_an_up_to_date_card(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    assert cards.main(["--check"]) == 0, capsys.readouterr().err
    assert all((d / "README.md").is_file() for d in MODELS.iterdir() if d.is_dir())


def test_a_card_names_its_env_its_command_and_its_benchmark_rows(tmp_path):
    rows = cards.read_rows([ROOT / p for p in cards.BENCHMARK_CSVS])
    assert [r["condition"] for r in rows].count("mismatch_5") >= 3  # the robustness rows
    text = cards.card(MODELS / "table_period1_apex", rows)
    assert "`gym.make('LCEBalloonJumpApex-v0')`" in text
    assert "`lce_jump_env.load_policy('table_period1_apex')`" in text
    assert "python -m agents.tabulate --value" in text and "46.8 min" in text
    assert "| period1_apex | nominal | 200 | 100.0 % [98, 100] |" in text
    assert "| period1_apex | mismatch_5 | 200 | 0.5 % [0, 3] |" in text
    assert "| hold_apex | nominal |" in text  # the tasks that evaluate its models
    # a changed benchmark row makes the card stale
    rows = [dict(r, success="0.5") if r["task"] == "period1_apex" else r for r in rows]
    assert cards.card(MODELS / "table_period1_apex", rows) != text
