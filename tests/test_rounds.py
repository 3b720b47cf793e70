"""The round loop the round-based trainers share (agents.lib.rounds)."""

from __future__ import annotations

import json

import pytest

from agents.lib.rounds import Rounds


def _meta():
    return {"rounds": [], "wall_seconds_total": 5.0}


@pytest.mark.nojit
def test_rounds_append_records_write_meta_and_rank_the_best(tmp_path):
    mpath = tmp_path / "meta.json"
    runner = Rounds(_meta(), mpath, 3, desc="t", score="eval", best_name="best_eval",
                    progress=False)
    assert runner.best is None and runner.done == 0
    saved = []

    def one(rnd):
        score = [0.5, 0.2, 0.5][rnd]
        if runner.improves(score):
            saved.append(rnd)
        return {"eval": score}, {}

    meta = runner.run(one)
    assert [r["round"] for r in meta["rounds"]] == [0, 1, 2] and saved == [0, 2]  # ties: later
    assert list(meta["rounds"][0]) == ["round", "eval", "wall_seconds"]
    assert meta["status"] == "finished" and meta["best_eval"] == 0.5
    assert json.loads(mpath.read_text()) == meta and meta["wall_seconds_total"] >= 5.0
    # a finished run continued to more rounds carries on from its records
    more = Rounds(meta, mpath, 4, desc="t", score="eval", best_name="best_eval", progress=False)
    assert more.done == 3 and more.best == 0.5 and not more.improves(0.4)


@pytest.mark.nojit
def test_an_interrupt_keeps_the_finished_rounds(tmp_path):
    mpath = tmp_path / "meta.json"

    def one(rnd):
        if rnd == 1:
            raise KeyboardInterrupt
        return {"eval": 1.0}, {}

    meta = Rounds(_meta(), mpath, 5, desc="t", score="eval", best_name="best_eval",
                  progress=False).run(one)
    assert meta["status"] == "interrupted" and len(meta["rounds"]) == 1
    assert json.loads(mpath.read_text())["status"] == "interrupted"
    none = Rounds(_meta(), tmp_path / "m2.json", 2, desc="t", score="eval", best_name="best",
                  progress=False).run(lambda rnd: (_ for _ in ()).throw(KeyboardInterrupt))
    assert none["best"] is None and none["rounds"] == []  # strict JSON: no -inf, no NaN
