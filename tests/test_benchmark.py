"""The benchmark's measuring: batch-invariant outcomes, the loader, paired statistics, the env's
robustness options, and the benchmark command itself."""

import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env  # noqa: F401
from lce_jump_env.control.controllers import DelayedFeedback
from agents.lib.episodes import hold_steps_for, run_episodes, run_single
from lce_jump_env.control.policies import ControllerPolicy, ObsNormalizer, SB3Policy, load_policy, mlp_forward
from agents.lib.registry import CACHE_VERSION
from agents.lib.stats import mcnemar, paired_bootstrap, wilson_ci

MODELS = Path(__file__).resolve().parent.parent / "lce_jump_env" / "models"


def _same(a, b):
    """Outcome dicts equal field by field (NaN equals NaN)."""
    da, db = a.as_dict(), b.as_dict()
    for k in da:
        x, y = da[k], db[k]
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        if x != y:
            return False
    return True


# ---------------------------------------------------------------------------- batch invariance
def test_sb3_policy_batched_equals_one_env_per_seed():
    """The seeds of the issue where a torch batch pass flipped outcomes: batched and one
    gym.make env per seed agree seed by seed, including 240 beats past the limit."""
    pol = lce_jump_env.load_policy(MODELS / "ppo_period2_cycle")
    seeds = list(range(20000, 20006))
    hold = hold_steps_for(pol.env_id, pol.env_kwargs)
    batched = run_episodes(pol, seeds, hold_steps=hold)
    single = run_single(pol, seeds, hold_steps=hold)
    chunked = run_episodes(pol, seeds, hold_steps=hold, chunk=4)
    assert all(_same(a, b) for a, b in zip(batched, single))
    assert all(_same(a, b) for a, b in zip(batched, chunked))
    assert len({o.actions_hash for o in batched}) == len(seeds)  # six different episodes
    assert any(o.success for o in batched) and not all(o.success for o in batched)


def test_classical_and_planner_batched_equal_single():
    q = ControllerPolicy("df", "LCEBalloonJump-v0", {}, lambda: DelayedFeedback(-0.2, 1))
    a, b = run_episodes(q, [5, 6, 7], steps=120, hold_steps=30), run_single(q, [5, 6, 7], steps=120,
                                                                            hold_steps=30)
    assert all(_same(x, y) for x, y in zip(a, b))
    fvi = load_policy(MODELS / "fvi_period1_cycle")
    a = run_episodes(fvi, [20000, 20001, 20002], steps=30)
    b = run_single(fvi, [20000, 20001, 20002], steps=30)
    assert all(_same(x, y) for x, y in zip(a, b))


def test_mlp_forward_rows_do_not_depend_on_the_batch():
    rng = np.random.default_rng(0)
    layers = [(rng.standard_normal((64, 7)), rng.standard_normal(64), 1),
              (rng.standard_normal((64, 64)), rng.standard_normal(64), 3),
              (rng.standard_normal((2, 64)), rng.standard_normal(2), 0)]
    X = rng.standard_normal((301, 7))
    full = mlp_forward(X, layers)
    assert np.array_equal(np.vstack([mlp_forward(X[i:i + 1], layers) for i in range(40)]), full[:40])
    assert np.array_equal(mlp_forward(X[:77], layers), full[:77])
    ref = np.tanh(X @ layers[0][0].T + layers[0][1])
    ref = ref @ layers[1][0].T + layers[1][1]
    ref = ref / (1 + np.exp(-ref))
    ref = ref @ layers[2][0].T + layers[2][1]
    np.testing.assert_allclose(full, ref, rtol=1e-10, atol=1e-10)
    with pytest.raises(ValueError, match="inputs"):
        mlp_forward(X[:, :3], layers)


# ---------------------------------------------------------------------------- the loader
@pytest.mark.parametrize("folder", sorted(p.name for p in MODELS.iterdir() if p.is_dir()))
def test_every_shipped_model_loads_and_acts(folder):
    pol = load_policy(MODELS / folder)
    env = gym.make(pol.env_id, **pol.env_kwargs)
    obs, info = env.reset(seed=3)
    pol.reset(seed=3, env=env.unwrapped)
    for _ in range(3):
        a = pol.act(obs, info)
        assert env.action_space.contains(a.astype(np.float32))
        obs, r, term, trunc, info = env.step(a)
    assert pol.needs_simulator == folder.startswith("fvi")


def test_sb3_policy_matches_sb3_predict():
    from stable_baselines3 import PPO

    d = MODELS / "ppo_period1_cycle"
    pol = load_policy(d)
    model = PPO.load(d / "model.zip", device="cpu")
    norm = ObsNormalizer.load(d / "vecnormalize.npz")
    env = gym.make(pol.env_id)
    obs, _ = env.reset(seed=1)
    O = []
    for _ in range(30):
        O.append(obs)
        obs, *_ = env.step(env.action_space.sample())
    O = np.array(O)
    ref, _ = model.predict(norm(O).astype(np.float32), deterministic=True)
    np.testing.assert_allclose(pol.forward(O), ref, atol=1e-5)


def test_loader_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no model folder"):
        load_policy(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="neither model.zip"):
        load_policy(tmp_path / "empty")
    bad = tmp_path / "ppo_bad"
    bad.mkdir()
    (bad / "model.zip").write_bytes(b"not a zip")
    (bad / "config.yaml").write_text((MODELS / "ppo_periodic" / "config.yaml").read_text())
    with pytest.raises(ValueError, match="not a readable SB3 model"):
        load_policy(bad)
    # a pickle is refused unless trusted
    import shutil

    d = tmp_path / "ppo_pickle"
    shutil.copytree(MODELS / "ppo_periodic", d)
    (d / "vecnormalize.npz").unlink()
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    VecNormalize(DummyVecEnv([lambda: gym.make("LCEBalloonJump-v0")])).save(str(d / "vecnormalize.pkl"))
    with pytest.raises(PermissionError, match="pickle"):
        load_policy(d)
    assert isinstance(load_policy(d, trust_pickle=True), SB3Policy)
    fvi = load_policy(MODELS / "fvi_period1_cycle")
    with pytest.raises(ValueError, match="planner"):
        fvi.reset(seed=0)


# ---------------------------------------------------------------------------- statistics
def test_mcnemar_exact():
    m = mcnemar([True] * 18 + [False] * 5, [False] * 23)
    assert (m.a_only, m.b_only) == (18, 0) and m.p == pytest.approx(2 * 0.5 ** 18) and m.a_better
    m = mcnemar([True, False, True, False], [False, True, True, False])
    assert (m.a_only, m.b_only, m.p) == (1, 1, 1.0) and not m.a_better and not m.b_better
    # concordant pairs carry no information: 3 : 0 is not significant (p = 0.25)
    m = mcnemar([True] * 103, [True] * 100 + [False] * 3)
    assert m.p == pytest.approx(0.25) and not m.a_better
    with pytest.raises(ValueError, match="equal lengths"):
        mcnemar([True], [True, False])


def test_paired_bootstrap_sees_a_paired_shift_an_unpaired_view_misses():
    rng = np.random.default_rng(1)
    base = rng.normal(5.0, 2.0, 200)  # large spread between seeds
    a = base + 0.1 + rng.normal(0, 0.05, 200)  # small, consistent gain
    d = paired_bootstrap(a, base)
    assert d.a_better and d.low > 0.08 and d.high < 0.12 and d.p < 0.01
    d0 = paired_bootstrap(base + rng.normal(0, 0.05, 200), base)
    assert not d0.a_better and not d0.b_better
    k, lo, hi = wilson_ci(90, 200)
    assert lo < 0.45 < hi and hi - lo < 0.15


# ---------------------------------------------------------------------------- env options
def test_obs_noise_disturbs_the_sensor_not_the_plant():
    clean = gym.make("LCEBalloonJumpCycle-v0")
    noisy = gym.make("LCEBalloonJumpCycle-v0", obs_noise=1e-3)
    o0, _ = clean.reset(seed=4)
    o1, _ = noisy.reset(seed=4)
    d = []
    for k in range(60):
        a = np.array([0.3 * np.sin(k)], np.float32)
        o0, *_ = clean.step(a)
        o1, *_ = noisy.step(a)
        d.append(o1[:5] - o0[:5])
        np.testing.assert_array_equal(clean.unwrapped.state, noisy.unwrapped.state)
    d = np.array(d)
    assert 0.7e-3 < d.std() < 1.3e-3 and abs(d.mean()) < 3e-4
    assert o0[5] == o1[5]  # the coating flag stays exact (a photodiode's switch)
    assert (o0[6:] != o1[6:]).all()  # the apex heights come from the height sensor: noised
    # the planner's view: the true state plus the same noise, in physical units
    core = noisy.unwrapped.core
    from lce_jump_env.envs.env import OBS_SCALE

    np.testing.assert_allclose((core.sensor_state()[0] - core.S[0]) / OBS_SCALE[:5],
                               d[-1], atol=1e-6)
    # reproducible by seed, and vector == single
    v = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     obs_noise=1e-3)
    ov, _ = v.reset(seed=[4, 5])
    o1, _ = noisy.reset(seed=4)
    np.testing.assert_array_equal(ov[0], o1)


def test_unobserved_phi_reads_zero_and_changes_nothing_else():
    a, b = gym.make("LCEBalloonJump-v0"), gym.make("LCEBalloonJump-v0", observe_phi=False)
    oa, _ = a.reset(seed=2)
    ob, _ = b.reset(seed=2)
    for _ in range(20):
        assert ob[4] == 0.0 and oa[4] != 0.0
        np.testing.assert_array_equal(np.delete(oa, 4), np.delete(ob, 4))
        oa, *_ = a.step(np.array([0.5], np.float32))
        ob, *_ = b.step(np.array([0.5], np.float32))
    assert np.isnan(b.unwrapped.core.sensor_state()[0, 4])


def test_param_jitter_draws_the_plant_within_its_band():
    e = gym.make("LCEBalloonJump-v0", param_jitter=0.02)
    nom = np.array(lce_jump_env.BalloonParams(I=0.51).as_array())
    got = []
    for s in range(6):
        e.reset(seed=s)
        p = np.array(e.unwrapped.params.as_array())
        assert np.all(np.abs(p / nom - 1) <= 0.02 + 1e-12)
        got.append(p)
    assert np.unique(np.array(got)[:, -1]).size == 6
    e.reset(seed=3)
    np.testing.assert_array_equal(e.unwrapped.params.as_array(), got[3])
    # the nominal model stays what controllers know
    assert e.unwrapped.settings.plant.params.I == 0.51
    snap = e.unwrapped.core.snapshot(sensed=True)
    np.testing.assert_array_equal(snap["PB"][0], nom)


@pytest.mark.parametrize("kw, match", [({"obs_noise": -1e-3}, "obs_noise"),
                                       ({"obs_noise": float("nan")}, "obs_noise"),
                                       ({"param_jitter": 0.7}, "param_jitter"),
                                       ({"observe_phi": "no"}, "observe_phi")])
def test_robustness_options_refuse_bad_values(kw, match):
    with pytest.raises((ValueError, TypeError), match=match):
        gym.make("LCEBalloonJump-v0", **kw)


def test_planner_plans_from_the_sensed_state():
    """With noise, fvi's snapshot is the sensed state; without it the truth (equal arrays)."""
    e = gym.make("LCEBalloonJumpCycle-v0", obs_noise=1e-3)
    e.reset(seed=0)
    c = e.unwrapped.core
    assert not np.array_equal(c.snapshot(sensed=True)["S"], c.snapshot()["S"])
    e = gym.make("LCEBalloonJumpCycle-v0")
    e.reset(seed=0)
    c = e.unwrapped.core
    assert np.array_equal(c.snapshot(sensed=True)["S"], c.snapshot()["S"])


# ---------------------------------------------------------------------------- the command
def test_benchmark_command_writes_both_leagues_and_resumes(tmp_path, capsys):
    import csv

    from agents.benchmark import main

    out, cache = tmp_path / "docs", tmp_path / "c.json"
    argv = ["--cases", "period1_cycle", "--controllers", "uncontrolled", "best_constant", "fvi",
            "--seeds", "3", "--conditions", "nominal", "noise_1e-3", "--out", str(out),
            "--cache", str(cache)]
    assert main(argv) == 0
    md = (out / "benchmark.md").read_text()
    # one leaderboard per id: both leagues in one table, best first, no row without a cell
    assert "## Leaderboard" in md and "(case `period1_cycle`)" in md
    table = [ln for ln in md.splitlines() if ln.startswith("| 1 | ") or ln.startswith("| 2 | ")
             or ln.startswith("| 3 | ")]
    assert [ln.split(" | ")[1] for ln in table][0] == "fvi"
    assert {ln.split(" | ")[2] for ln in table} == {"policy", "planner"}
    assert "not trained" not in md and "only on" not in md
    assert "holds 240 beats" in md and "success: noise 1e-3" in md and "McNemar" in md
    rows = list(csv.DictReader(open(out / "benchmark.csv")))
    assert {(r["controller"], r["condition"]) for r in rows} == {
        (c, k) for c in ("uncontrolled", "best_constant", "fvi") for k in ("nominal", "noise_1e-3")}
    assert {r["league"] for r in rows if r["controller"] == "fvi"} == {"planner"}
    before = cache.read_bytes()
    assert main(argv) == 0  # everything from the cache
    assert cache.read_bytes() == before
    cache.write_text("{ truncated")
    assert main(argv[:-2] + ["--cache", str(cache), "--controllers", "uncontrolled"]) == 0
    assert "unusable" in capsys.readouterr().err
    assert (tmp_path / "c.json.corrupt").is_file()


def test_the_report_is_rebuilt_from_the_cells_file_alone(tmp_path, monkeypatch):
    """--report computes nothing: from a gzip cells file it writes the same CSV as the run
    that made the cells, and a cell not computed is left out (not computed, not an error)."""
    import gzip

    import agents.benchmark as bm

    out, cells = tmp_path / "run", tmp_path / "cells.json.gz"
    argv = ["--cases", "period1_cycle", "--controllers", "uncontrolled", "best_constant",
            "--seeds", "3", "--conditions", "nominal", "mismatch", "--cache", str(cells)]
    assert bm.main(argv + ["--out", str(out)]) == 0
    raw = cells.read_bytes()
    assert raw[:2] == b"\x1f\x8b" and json.loads(gzip.decompress(raw))["version"] == CACHE_VERSION
    monkeypatch.setattr(bm, "run_cell", lambda *a: pytest.fail("--report computed a cell"))
    monkeypatch.setattr(bm, "tune", lambda case, cache, save: cache[f"tune{CACHE_VERSION}/{case}"])
    rep = tmp_path / "report"
    assert bm.main(argv + ["--out", str(rep), "--report"]) == 0
    assert (rep / "benchmark.csv").read_text() == (out / "benchmark.csv").read_text()
    assert cells.read_bytes() == raw  # --report writes no cells
    # a condition never computed is left out; a case never tuned too
    assert bm.main(argv[:-5] + ["--conditions", "nominal", "noise_1e-3", "--cache", str(cells),
                                "--out", str(rep), "--report"]) == 0
    import csv

    rows = list(csv.DictReader(open(rep / "benchmark.csv")))
    assert {r["condition"] for r in rows} == {"nominal"}
    assert bm.main(["--cases", "hold", "--cache", str(cells), "--out", str(rep), "--report"]) == 0
    assert list(csv.DictReader(open(rep / "benchmark.csv"))) == []


def test_the_remote_path_gives_the_local_cells_in_any_order(tmp_path, monkeypatch):
    """On a cluster a worker rebuilds each policy from its name (``remote_cell``) and the cells
    come back in any order: an executor that is not the local one and returns them last first
    (no Ray needed) gives the cells and the CSV of the local run."""
    import contextlib
    import csv

    import agents.benchmark as bm
    from lce_jump_env.distributed import LocalExecutor

    class LastFirst(LocalExecutor):
        name = "last-first"

        def imap(self, fn, chunks, *common):
            return reversed(list(super().imap(fn, chunks, *common)))

    argv = ["--cases", "period1_cycle", "--controllers", "uncontrolled", "best_constant", "fvi",
            "--seeds", "2", "--conditions", "nominal", "noise_1e-3"]

    def run(name):
        out, cache = tmp_path / name, tmp_path / f"{name}.json"
        assert bm.main(argv + ["--out", str(out), "--cache", str(cache)]) == 0
        cells = json.loads(cache.read_text())
        rows = [{k: v for k, v in r.items() if k != "wall_s"}
                for r in csv.DictReader(open(out / "benchmark.csv"))]
        return {k: v["episodes"] for k, v in cells.items() if k.startswith("v")
                and k != "version"}, rows, cells

    here, rows_here, cells = run("local")
    tuned = {k: v for k, v in cells.items() if k.startswith("tune")}
    (tmp_path / "remote.json").write_text(json.dumps({"version": CACHE_VERSION, **tuned}))
    remote_calls, remote_cell = [], bm.remote_cell
    @contextlib.contextmanager
    def last_first(address):
        yield LastFirst()

    monkeypatch.setattr(bm, "maybe_ray", last_first)
    monkeypatch.setattr(bm, "remote_cell",
                        lambda *a: remote_calls.append(a[:2]) or remote_cell(*a))
    there, rows_there, _ = run("remote")
    assert len(here) == 6 and here == there
    assert rows_here == rows_there
    assert sorted(set(remote_calls)) == [("best_constant", "period1_cycle"),
                                         ("fvi", "period1_cycle"), ("uncontrolled", "period1_cycle")]


def test_evaluate_refuses_a_model_of_another_env_and_a_truncated_zip(tmp_path, capsys):
    import shutil

    from agents.evaluate import main

    d = tmp_path / "ppo_other"
    shutil.copytree(MODELS / "ppo_periodic", d)
    cfg = (d / "config.yaml").read_text().replace("LCEBalloonJump-v0", "LCEBalloonJumpDual-v0")
    (d / "config.yaml").write_text(cfg)
    assert main([str(d), "--episodes", "1", "--out", str(tmp_path / "o")]) == 2
    assert "trained on another env" in capsys.readouterr().err
    t = tmp_path / "ppo_trunc"
    shutil.copytree(MODELS / "ppo_periodic", t)
    z = (t / "model.zip").read_bytes()
    (t / "model.zip").write_bytes(z[: len(z) // 2])
    assert main([str(t), "--episodes", "1", "--out", str(tmp_path / "o")]) == 2
    assert "not a readable SB3 model" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # nothing written before the checks


def test_hold_and_capture_variants_start_near_the_orbit():
    from lce_jump_env.envs.tasks import ORBIT_2505

    orbit = np.array(ORBIT_2505)
    for env_id, scale in (("LCEBalloonJumpHold-v0", 1e-3), ("LCEBalloonJumpCapture-v0", 1e-2)):
        e = gym.make(env_id)
        d = []
        for s in range(8):
            e.reset(seed=s)
            d.append(e.unwrapped.state - orbit)
        d = np.array(d)
        # perturbed at the stated size, then one beat to the first section (multiplier -2.34)
        assert 0.3 * scale < np.abs(d[:, 0]).max() < 15 * scale
        assert np.abs(d[:, 3]).max() < 1e-8  # on the section: rdot = 0
        e.reset(seed=3)
        np.testing.assert_array_equal(e.unwrapped.state - orbit, d[3])  # reproducible by seed
    with pytest.raises(ValueError, match="start_state"):
        gym.make("LCEBalloonJumpCycle-v0", start_noise=1e-3)


def test_section_lqr_holds_the_hold_variant():
    """The graded step's premise: the section LQR holds most starts within 1e-3."""
    from lce_jump_env.control.controllers import SectionOGY, section_model

    m = section_model("LCEBalloonJumpCycle-v0")
    pol = ControllerPolicy("lqr", "LCEBalloonJumpHold-v0", {}, lambda: SectionOGY(m, window=1.0))
    outs = run_episodes(pol, range(8))
    assert sum(o.success for o in outs) >= 6


def test_lqr_reward_of_the_orbit_features_wrapper():
    """Training mode of configs/ppo_hold.yaml: the dense reward exp(-q/rho) is large near the
    orbit and vanishes on the chaos; the observation transform does not depend on it."""
    from lce_jump_env.control.features import OrbitFeaturesVecEnv, wrapper_transform
    from lce_jump_env.envs.vector import make_sb3_vec_env

    def bonus(env_id):
        plain = make_sb3_vec_env(env_id, n_envs=4)
        wrapped = OrbitFeaturesVecEnv(make_sb3_vec_env(env_id, n_envs=4), w_lqr=1.0)
        plain.seed(3)
        wrapped.seed(3)
        plain.reset()
        wrapped.reset()
        out = []
        for _ in range(5):
            a = np.zeros((4, 1), np.float32)
            _, r0, _, _ = plain.step(a)
            _, r1, _, _ = wrapped.step(a)
            out.append(r1 - r0)
        return np.array(out)

    near, far = bonus("LCEBalloonJumpHold-v0"), bonus("LCEBalloonJumpCycle-v0")
    assert np.all((near >= 0) & (near <= 1 + 1e-6)) and near[0].min() > 0.05
    assert far.max() < 0.05
    t = wrapper_transform([{"agents.features.OrbitFeaturesVecEnv": {"scale": 0.005, "w_lqr": 1.0}}])
    assert t(np.zeros((1, 10), np.float32)).shape == (1, 14)
    with pytest.raises(ValueError, match="w_lqr"):
        OrbitFeaturesVecEnv(make_sb3_vec_env("LCEBalloonJumpCycle-v0", n_envs=1), w_lqr=-1.0)


def test_a_plant_at_rest_is_no_success():
    """The plant seed 20001 drew with +-2 % parameters (which param_jitter now draws again: it
    cannot beat), set exactly: the beating dies (R_p above the lit equilibrium) and the balloon
    sits on the substrate after its last, equal returns, which the return criterion alone would
    still call period-1 jumping; neither the env's is_success nor the benchmark does."""
    from gymnasium.utils import seeding

    from lce_jump_env.envs.core import EnvSettings

    st = EnvSettings.from_kwargs(task="periodic", decision="cycle", param_jitter=0.02)
    _, pa, _ = st.draw_start(seeding.np_random(20001)[0], None)
    dead = {"params": dict(zip(lce_jump_env.PARAM_NAMES, pa.tolist()))}
    env = gym.make("LCEBalloonJumpCycle-v0")
    env.reset(seed=20001, options=dead)  # the same start as the jittered draw (init_noise first)
    for _ in range(120):
        *_, info = env.step(np.zeros(1, np.float32))
    assert not info["lit"] and info["n_apexes"] == 0  # at rest: no light, no jump
    assert not info["is_success"]
    # the vector env the benchmark's episodes run on says the same
    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=1,
                        vectorization_mode="vector_entry_point")
    venv.reset(seed=20001, options=dead)
    for _ in range(120):
        *_, info = venv.step(np.zeros((1, 1), np.float32))
    assert not info["is_success"][0]


def test_every_registered_controller_builds_from_the_registry():
    """``agents.lib.registry.controller_for`` builds every default controller name on the main
    task (a policy, its setting and its fingerprint; nothing runs), the model folders too."""
    pytest.importorskip("torch")
    from agents.lib.registry import CONTROLLERS, controller_for, model_folders

    tuned = {"best_constant": [0.0], "apex_constant": [0.5], "best_gain": 0.5,
             "ogy_model": {"h_star": 2.5, "a": [0.1, -0.2], "g": 0.3, "g_prev": 0.0,
                           "resid": 0.1, "n_points": 10}}
    names = list(CONTROLLERS) + [n for n in model_folders(MODELS, "period1_cycle")
                                 if n not in CONTROLLERS]
    built = {}
    for name in names:
        pol, setting, fp = controller_for(name, "period1_cycle", tuned, MODELS)
        assert isinstance(setting, str) and setting
        if pol is not None:
            assert fp and pol.env_id == "LCEBalloonJumpCycle-v0"
            built[name] = pol.needs_simulator
    assert {"mpc", "fvi", "fvi_lqr"} <= {n for n, sim in built.items() if sim}
    assert {"uncontrolled", "random", "best_constant", "delayed_feedback", "ogy",
            "ogy_section", "ppo"} <= set(built)
    assert controller_for("sac", "chaotic", tuned, MODELS)[0] is None  # not trained there


# ---------------------------------------------------------------------------- the tree search
def test_tree_search_is_batch_invariant_and_scores_what_a_copy_pays():
    """The planner ``tree`` (lce_jump_env.control.tree): batched equals one env per seed; its score of a
    sequence is the sum of ``h - offset`` over the apexes a copy of the env makes under it."""
    from lce_jump_env.control.policies import PlannerPolicy
    from lce_jump_env.control.tree import TreeConfig, TreeSearchController
    from lce_jump_env.plant import plant_of

    pol = PlannerPolicy("tree", "LCEBalloonJumpCycle-v0", {"task": "height"},
                        lambda n: TreeSearchController(depth=2))
    a = run_episodes(pol, [20000, 20001, 20002], steps=10)
    b = run_single(pol, [20000, 20001, 20002], steps=10)
    assert all(_same(x, y) for x, y in zip(a, b))

    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        task="height")
    venv.reset(seed=[3, 4])
    for _ in range(5):
        venv.step(np.ones((2, 1), np.float32))
    ctrl = TreeSearchController(TreeConfig(depth=2, levels=(-1.0, 0.0, 1.0), offset=4.0))
    ctrl.attach(venv)
    S = ctrl.scores()
    assert S.shape == (2, 9) and np.isfinite(S).all()
    core = plant_of(venv)
    for j, seq in enumerate(ctrl.seqs):
        copy = core.clone()
        n0 = copy.apex_count()
        paid = np.zeros(2)
        for act in seq:
            copy.step(np.full(2, act, np.float32))
            n1 = copy.apex_count()
            for i in range(2):
                if n1[i] > n0[i]:
                    paid[i] += (copy.recent_apexes(int(n1[i] - n0[i]), [i])[0] - 4.0).sum()
            n0 = n1
        np.testing.assert_allclose(S[:, j], paid, rtol=0, atol=1e-12)
    assert len(np.unique(np.round(S, 9))) > 2  # the sequences differ
    venv.close()


@pytest.mark.parametrize("kw, match", [({"depth": 0}, "depth"), ({"levels": (1.0,)}, "levels"),
                                       ({"levels": (-1.0, 2.0)}, "levels"),
                                       ({"offset": float("nan")}, "offset"),
                                       ({"depth": 8, "levels": (-1.0, 0.0, 1.0)}, "4096")])
def test_tree_config_refuses_bad_values(kw, match):
    from lce_jump_env.control.tree import TreeConfig

    with pytest.raises((TypeError, ValueError), match=match):
        TreeConfig(**kw)


def test_the_period_one_goal_names_a_policy_that_meets_both_numbers():
    """The goal line prefers a policy with 90 % nominal and 80 % at 1e-4 noise to one with a
    higher nominal rate that fails under noise; without such a policy it names the best nominal
    one, not reached."""
    from agents.lib.report import goals

    def cell(k, n=20):
        return {"episodes": [{"seed": i, "success": i < k, "holds": None, "on_target": 0.0,
                              "apex_mean": 2.5, "episode_return": 0.0, "control_effort": 0.0,
                              "stabilised_at": None} for i in range(n)]}

    def ctrl(nom, noisy):
        return {"league": "policy", "cells": {"nominal": cell(nom), "noise_1e-4": cell(noisy)}}

    res = {"cases": {"period1_cycle": {"controllers": {"table": ctrl(19, 13)}},
                     "period1_apex": {"controllers": {"table": ctrl(18, 17)}}}}
    line = next(x for x in goals(res) if "period 1 from the chaos" in x)
    assert line.startswith("- **period 1 from the chaos**: reached") and "`period1_apex`" in line
    res["cases"]["period1_apex"]["controllers"]["table"] = ctrl(18, 15)
    line = next(x for x in goals(res) if "period 1 from the chaos" in x)
    assert "not reached" in line and "`period1_cycle`" in line and "65 %" in line


def test_training_time_adds_a_tables_value_and_names_what_is_missing(tmp_path, capsys):
    from agents import benchmark
    from agents.lib.provenance import training_time

    def folder(name, secs, model=None, zip_=False):
        d = tmp_path / name
        d.mkdir()
        (d / "meta.json").write_text(json.dumps({"algo": name.split("_")[0],
                                                 "wall_seconds_total": secs}))
        if model is not None:
            (d / "model.json").write_text(json.dumps(model))
        if zip_:
            (d / "model.zip").write_bytes(b"")
        return d

    folder("fvi_p", 3000.0, {"gamma": 0.95})
    tab = folder("table_p", 900.0, {"kind": "table", "value_from": "lce_jump_env/models/fvi_p"})
    folder("ppo_p", 600.0, zip_=True)
    t = training_time(tab)
    assert t["builds_on"] == "fvi_p" and t["policy"]
    assert t["minutes"] == 15.0 and t["total_minutes"] == 65.0
    assert not training_time(tmp_path / "fvi_p")["policy"]  # a planner
    assert benchmark.main(["--training", "--models", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| table_p | policy | tabulate" not in out  # the algo is the meta's
    assert "| table_p | policy | table | 15.0 | fvi_p | 65.0 | **no** |" in out
    assert "| ppo_p | policy | ppo | 10.0 | - | 10.0 | yes |" in out
    assert "1 of 2 policies train within the budget; over it: `table_p`." in out
    (tmp_path / "fvi_p" / "meta.json").unlink()
    with pytest.raises(FileNotFoundError, match="fvi_p.*training time is unknown"):
        training_time(tab)
    (tab / "meta.json").write_text("{}")
    with pytest.raises(ValueError, match="wall_seconds_total"):
        training_time(tab)


def test_the_leaderboard_says_why_an_id_has_no_controller_of_a_league():
    """An id's reference row names its best policy and planner, or why none applies: each
    controller's reason (not trained, another case) or that it applies but has not run."""
    from agents.lib.report import leaderboard, why_none

    cell = {"episodes": [{"seed": 20000 + i, "success": i % 2 == 0, "on_target": 0.5,
                          "holds": False, "apex_mean": 3.0, "episode_return": 1.0,
                          "control_effort": 0.0, "stabilised_at": None} for i in range(4)]}
    tr = {"controllers": {
        "best_constant": {"setting": "a = 0", "league": "policy", "cells": {"nominal": cell},
                          "applies": True},
        "table": {"setting": "not trained (models/table_periodic missing)", "league": "policy",
                  "cells": {}, "applies": False},
        "fvi": {"setting": "lookahead", "league": "planner", "cells": {}, "applies": True},
        "mpc": {"setting": "only on period1_cycle", "league": "planner", "cells": {},
                "applies": False}}}
    assert why_none(tr, "planner") == "`fvi`: not run yet; `mpc`: made for other ids"
    assert why_none(tr, "policy", skip=("best_constant",)) == "`table`: not trained for this id"
    row = [ln for ln in leaderboard({"cases": {"periodic": tr}}) if "LCEBalloonJump-v0" in ln][0]
    assert "none (`table`: not trained for this id)" in row
    assert "none (`fvi`: not run yet; `mpc`: made for other ids)" in row
    assert row.endswith("| 50 % [15, 85] |")
    # a policy no better than the constant is not the id's reference
    tr["controllers"]["table"] = {"setting": "t", "league": "policy", "cells": {"nominal": cell},
                                  "applies": True,
                                  "vs_best_constant": {"nominal": {"verdict": "no difference"}}}
    row = [ln for ln in leaderboard({"cases": {"periodic": tr}}) if "LCEBalloonJump-v0" in ln][0]
    assert "none above the constant (best: `table` 50 % [15, 85], no difference)" in row


def test_cells_files_merge_and_a_differing_cell_is_refused(tmp_path, capsys):
    """--merge adds the cells another run computed (e.g. on another machine) to --cache; the
    same key with other outcomes is an error naming it, and the cache is left unchanged."""
    from agents.benchmark import main
    from agents.lib.cells import read_cells, write_cells

    ep = {"seed": 20000, "success": True}
    a = {"version": CACHE_VERSION, "v/x/a/nominal/1": {"episodes": [ep], "wall_s": 1.0}}
    b = {"version": CACHE_VERSION, "v/x/a/nominal/1": {"episodes": [ep], "wall_s": 9.0},
         "v/x/b/nominal/2": {"episodes": [ep], "wall_s": 2.0}, "tune9/x": {"best_constant": [0]}}
    pa, pb = tmp_path / "a.json.gz", tmp_path / "b.json.gz"
    write_cells(pa, a)
    write_cells(pb, b)
    assert main(["--cache", str(pa), "--merge", str(pb), "--out", str(tmp_path / "o")]) == 0
    assert "2 cells added, 1 already" in capsys.readouterr().out
    merged = read_cells(pa)
    assert set(merged) == set(a) | set(b) and merged["v/x/a/nominal/1"]["wall_s"] == 1.0
    bad = {**b, "v/x/b/nominal/2": {"episodes": [{**ep, "success": False}], "wall_s": 2.0}}
    write_cells(pb, bad)
    before = pa.read_bytes()
    assert main(["--cache", str(pa), "--merge", str(pb), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "v/x/b/nominal/2 differs" in err and pa.read_bytes() == before
    write_cells(pb, {**b, "version": CACHE_VERSION - 1})
    assert main(["--cache", str(pa), "--merge", str(pb), "--out", str(tmp_path / "o")]) == 2
    assert "cache version" in capsys.readouterr().err
