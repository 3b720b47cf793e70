"""The benchmark's outcomes, frozen: a small run (one case, the best constant, a shipped policy
and a shipped planner, two conditions, three seeds) gives the CSV rows, the cell keys and the
per-seed outcomes that the benchmark gave before its registry and its command were
restructured (issue 26). A refactor of the benchmark changes none of them.

The fingerprints in the keys are the hashes of the shipped model folders ``ppo_period1_cycle``
and ``fvi_period1_cycle``: a retrained model changes them and its rows, and the expected values
here must then be produced again (by the benchmark before the change under test)."""

import csv

import pytest

from agents.lib.cells import read_cells

pytest.importorskip("torch")

ARGV = ["--cases", "period1_cycle", "--controllers", "best_constant", "ppo", "fvi_lqr",
        "--seeds", "3", "--conditions", "nominal", "noise_1e-3"]

#: benchmark.csv without its wall_s column
CSV_ROWS = [
    "task,controller,league,condition,n_seeds,setting,success,success_lo,success_hi,on_target,"
    "on_target_lo,on_target_hi,holds,holds_lo,holds_hi,apex_mean,apex_mean_lo,apex_mean_hi,"
    "episode_return,episode_return_lo,episode_return_hi,control_effort,control_effort_lo,"
    "control_effort_hi,stabilised_at,stabilised_at_lo,stabilised_at_hi,vs_best_constant,vs_p",
    "period1_cycle,best_constant,policy,nominal,3,a = +0.0 (the most tuning successes),0.0,0.0,"
    "0.5615,0.0,0.0,0.0,0.0,0.0,0.5615,3.88646,3.17424,4.77464,5.46813,3.73854,7.51544,0.0,0.0,"
    "0.0,nan,nan,nan,,",
    "period1_cycle,best_constant,policy,noise_1e-3,3,a = +0.0 (the most tuning successes),0.0,"
    "0.0,0.5615,0.0,0.0,0.0,0.0,0.0,0.5615,3.88646,3.17424,4.77464,5.46813,3.73854,7.51544,0.0,"
    "0.0,0.0,nan,nan,nan,,",
    "period1_cycle,ppo,policy,nominal,3,\"600064 steps, 5.6 min\",0.0,0.0,0.5615,0.0,0.0,0.0,0.0,"
    "0.0,0.5615,4.07774,2.73496,5.62442,5.27179,2.44273,7.17566,0.00336,0.00278,0.00448,nan,nan,"
    "nan,no difference,1.0",
    "period1_cycle,ppo,policy,noise_1e-3,3,\"600064 steps, 5.6 min\",0.0,0.0,0.5615,0.0,0.0,0.0,"
    "0.0,0.0,0.5615,3.64143,3.24873,4.39492,6.86142,4.62803,7.98626,0.00147,0.00121,0.00173,nan,"
    "nan,nan,no difference,1.0",
    "period1_cycle,fvi_lqr,planner,nominal,3,\"one-step lookahead (21 actions x 1 beat on the "
    "simulator) on a value from fitted value iteration, round 9 of 10, 28.2 min; the section LQR "
    "where the sensed q < 1 (K = [56, 263, -54, 42])\",1.0,0.4385,1.0,0.51667,0.01667,0.95,1.0,"
    "0.4385,1.0,2.82029,2.60253,3.14163,38.53699,3.94047,70.13702,0.34108,0.21423,0.46323,"
    "78.66667,59.0,100.0,no difference,0.25",
    "period1_cycle,fvi_lqr,planner,noise_1e-3,3,\"one-step lookahead (21 actions x 1 beat on the "
    "simulator) on a value from fitted value iteration, round 9 of 10, 28.2 min; the section LQR "
    "where the sensed q < 1 (K = [56, 263, -54, 42])\",0.0,0.0,0.5615,0.0,0.0,0.0,0.0,0.0,"
    "0.5615,2.67845,2.59437,2.73743,0.17778,-7.9947,6.78598,0.51106,0.459,0.56183,nan,nan,nan,"
    "no difference,1.0",
]

#: cell key -> per seed (seed, success, actions_hash, apex_mean to 9 decimals)
CELLS = {
    "v4/period1_cycle/best_constant/nominal/[0.0]/beating": [
        (20000, False, 0, 3.710502811), (20001, False, 0, 3.174244577),
        (20002, False, 0, 4.774639264)],
    "v4/period1_cycle/best_constant/noise_1e-3/[0.0]/beating": [
        (20000, False, 0, 3.710502811), (20001, False, 0, 3.174244577),
        (20002, False, 0, 4.774639264)],
    "v4/period1_cycle/ppo/nominal/cce28fc6cff5/beating": [
        (20000, False, 15968669464648482816, 5.624416273),
        (20001, False, 15672407915191336960, 3.873832782),
        (20002, False, 10846877889941471232, 2.734959126)],
    "v4/period1_cycle/ppo/noise_1e-3/cce28fc6cff5/beating": [
        (20000, False, 6334969830336102400, 4.394923789),
        (20001, False, 10954696323357474816, 3.248727516),
        (20002, False, 13425987017078996992, 3.280639686)],
    "v4/period1_cycle/fvi_lqr/nominal/0fd2eaab7564/hold1/beating": [
        (20000, True, 18371235600687693824, 2.602527469),
        (20001, True, 14836795461771198464, 2.716713392),
        (20002, True, 13921581892131356672, 3.141625847)],
    "v4/period1_cycle/fvi_lqr/noise_1e-3/0fd2eaab7564/hold1/beating": [
        (20000, False, 4969145453615513600, 2.594374302),
        (20001, False, 15519546762804068352, 2.703541967),
        (20002, False, 17545671979707662336, 2.737433699)],
}


def test_a_small_benchmark_gives_the_frozen_rows_keys_and_per_seed_outcomes(tmp_path):
    from agents.benchmark import main

    out, cache = tmp_path / "out", tmp_path / "cells.json"
    assert main(ARGV + ["--out", str(out), "--cache", str(cache)]) == 0
    with open(out / "benchmark.csv", newline="") as f:
        rows = list(csv.reader(f))
    wall = rows[0].index("wall_s")
    got = [",".join(f'"{v}"' if "," in v else v for i, v in enumerate(r) if i != wall)
           for r in rows]
    assert got == CSV_ROWS
    cells = read_cells(cache)
    assert sorted(k for k in cells if k.startswith("v")) == sorted(CELLS) + ["version"], (
        "other cell keys: a changed key format, or a retrained model folder (its fingerprint)")
    for key, want in CELLS.items():
        eps = cells[key]["episodes"]
        assert [(e["seed"], e["success"], e["actions_hash"], round(e["apex_mean"], 9))
                for e in eps] == want, key
    tuned = cells["tune4/period1_cycle"]
    assert (tuned["best_constant"], tuned["apex_constant"], tuned["best_gain"]) == ([0.0], [1.0], 0.2)
    assert tuned["ogy_model"]["n_points"] == 612
    assert round(tuned["ogy_model"]["h_star"], 9) == 2.664404833
