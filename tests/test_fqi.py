"""Fitted Q iteration (agents.fqi) and its policy (lce_jump_env.control.qpolicy.QPolicy): the exact beat
transitions it trains on, a run that resumes and exports, a policy that acts from the
observation alone and row by row, and the errors of bad settings and broken folders."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest
import torch

import lce_jump_env  # noqa: F401
from agents import fqi
from agents.lib.episodes import run_episodes, run_single
from lce_jump_env.control.policies import QPolicy
from lce_jump_env.control.qpolicy import beat_transitions, obs_features, section_features
from lce_jump_env.plant import plant_of, section_columns

HEIGHT = {"task": "height", "task_kwargs": {"w_light": 0.0, "offset": 5.0}}
TINY = dict(rounds=1, iters_first=2, iters=1, epochs=1, batch_size=256, hidden=8,
            n_random_envs=4, n_policy_envs=3, eval_episodes=2)


@pytest.mark.parametrize("decision", ["cycle", "apex"])
def test_beat_transitions_are_what_the_env_steps(decision):
    """Every level's beat from a snapshot: the next section state and the env's reward equal
    what the env itself does under that level, and the reward is each apex's h - offset; on
    either section (r max: (y, ydot, r, phi); apex: (y, r, rdot, phi))."""
    cols = section_columns(decision)
    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=8, vectorization_mode="vector_entry_point",
                        decision=decision, **HEIGHT)
    venv.reset(seed=3)
    for _ in range(20):
        venv.step(np.ones((8, 1), np.float32))
    core = plant_of(venv, "test")
    levels = np.array([-1.0, 0.5, 1.0])
    d = beat_transitions(core.snapshot(), core.config, levels, rows=3)  # rows: 3 chunks
    assert d["Xn"].shape == (8, 3, 4) and d["ok"].all()
    np.testing.assert_array_equal(d["reward"], d["sum_apex"] - 5.0 * d["n_apex"])
    assert d["n_apex"].sum() > 0
    obs, r, *_ = venv.step(np.full((8, 1), 0.5, np.float32))
    np.testing.assert_array_equal(r, d["reward"][:, 1])
    np.testing.assert_array_equal(core.section_state(cols=cols), d["Xn"][:, 1])
    if decision == "apex":  # each decision ends at an apex: ydot = 0 there
        np.testing.assert_allclose(core.states()[:, 1], 0.0, atol=1e-9)
    # the policy's features of a state are the observation's section columns
    np.testing.assert_allclose(section_features(core.section_state(cols=cols), cols),
                               obs_features(obs, cols), atol=1e-6)
    venv.close()


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fqi") / "run"
    meta = fqi.train(fqi.FQIConfig(**TINY), out, progress=False)
    return out, meta


def test_a_run_writes_its_folder_resumes_and_exports(tiny_run, tmp_path):
    out, meta = tiny_run
    for f in ("config.json", "meta.json", "model.json", "q.pt", "best_q.pt", "data.npz", "rng.pt"):
        assert (out / f).is_file(), f
    assert not (out / "q_round.pt").exists()  # the round's net is q.pt once it is evaluated
    assert [r["round"] for r in meta["rounds"]] == [0] and meta["status"] == "finished"
    assert math.isfinite(meta["rounds"][0]["eval"])
    n0 = meta["rounds"][0]["states"]
    assert n0 == 4 * gym.spec("LCEBalloonJumpCycle-v0").max_episode_steps
    # the same settings with more rounds continue after round 0 with the policy's states
    meta2 = fqi.train(fqi.FQIConfig(**{**TINY, "rounds": 2}), out, progress=False)
    assert [r["round"] for r in meta2["rounds"]] == [0, 1]
    assert meta2["rounds"][1]["states"] == n0 + 3 * gym.spec("LCEBalloonJumpCycle-v0").max_episode_steps
    assert len(meta2["commands"]) == 2
    # other settings in the same folder are refused
    with pytest.raises(ValueError, match="other settings"):
        fqi.train(fqi.FQIConfig(**{**TINY, "gamma": 0.9}), out, progress=False)
    dest = fqi.export(out, tmp_path / "model")
    assert not (dest / "data.npz").exists()
    pol = lce_jump_env.load_policy(dest)
    assert isinstance(pol, QPolicy) and not pol.needs_simulator
    # evaluated on the task, not the training reward: the registered id of Cycle-v0 + height
    assert (pol.env_id, pol.env_kwargs) == ("LCEBalloonJumpHeightCycle-v0", {})
    with pytest.raises(FileNotFoundError, match="lacks"):
        fqi.export(tmp_path / "nothing", tmp_path / "x")


def test_a_resumed_run_is_bit_identical_to_an_uninterrupted_one(tmp_path):
    import torch

    fqi.train(fqi.FQIConfig(**{**TINY, "rounds": 2}), tmp_path / "whole", progress=False)
    fqi.train(fqi.FQIConfig(**TINY), tmp_path / "split", progress=False)
    fqi.train(fqi.FQIConfig(**{**TINY, "rounds": 2}), tmp_path / "split", progress=False)
    a, b = (torch.load(tmp_path / d / "q.pt", weights_only=True) for d in ("whole", "split"))
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_the_policy_is_greedy_on_its_net_and_batch_invariant(tiny_run):
    out, _ = tiny_run
    pol = lce_jump_env.load_policy(out)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(40, 7)).astype(np.float32)
    net = pol.net
    with torch.no_grad():
        q_torch = net(torch.from_numpy(obs[:, [0, 1, 2, 4]])).numpy()
    q = pol.q_values(obs)
    np.testing.assert_allclose(q, q_torch, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(pol.forward(obs)[:, 0], pol.levels[np.argmax(q, 1)])
    # a row acts the same alone as in any batch
    one = np.concatenate([pol.forward(obs[i:i + 1]) for i in range(len(obs))])
    np.testing.assert_array_equal(one, pol.forward(obs))
    # whole episodes: batched equals one gym.make env per seed
    seeds = [20000, 20001, 20002]
    a, b = run_episodes(pol, seeds, steps=40), run_single(pol, seeds, steps=40)
    assert [x.as_dict() for x in a] == [y.as_dict() for y in b]


def test_an_apex_run_acts_on_the_apex_section_state(tmp_path):
    """fqi with one decision per apex: its model names the apex columns (y, r, rdot, phi), the
    policy reads them from the observation, and acts the same batched as one env at a time."""
    kw = {**HEIGHT, "decision": "apex"}
    out = tmp_path / "apex"
    fqi.train(fqi.FQIConfig(**{**TINY, "env_kwargs": kw}), out, progress=False)
    model = json.loads((out / "model.json").read_text())
    assert model["decision"] == "apex" and model["section_columns"] == [0, 2, 3, 4]
    data = np.load(out / "data.npz")
    assert np.abs(data["X"][:, 1] - 0.0).max() > 0.1  # rdot, not ydot (= 0 at an apex)
    pol = lce_jump_env.load_policy(out)
    assert pol.cols == [0, 2, 3, 4] and (pol.env_id, pol.env_kwargs) == ("LCEBalloonJumpHeightApex-v0", {})
    obs = np.random.default_rng(1).normal(size=(30, 7)).astype(np.float32)
    with torch.no_grad():
        q_torch = pol.net(torch.from_numpy(obs[:, [0, 2, 3, 4]])).numpy()
    np.testing.assert_allclose(pol.q_values(obs), q_torch, rtol=1e-5, atol=1e-5)
    seeds = [20000, 20001]
    a, b = run_episodes(pol, seeds, steps=30), run_single(pol, seeds, steps=30)
    assert [x.as_dict() for x in a] == [y.as_dict() for y in b]
    bad = tmp_path / "badcols"
    bad.mkdir()
    (bad / "model.json").write_text(json.dumps({**model, "section_columns": [0, 1, 2, 7]}))
    (bad / "best_q.pt").write_bytes((out / "best_q.pt").read_bytes())
    with pytest.raises(ValueError, match="section_columns"):
        QPolicy(bad)


@pytest.mark.parametrize("kw, err, match", [
    ({"levels": (-1.0,)}, ValueError, "at least two distinct"),
    ({"levels": (-1.0, 2.0)}, ValueError, "levels"),
    ({"gamma": 1.0}, ValueError, "gamma"),
    ({"rounds": 0}, ValueError, "rounds"),
    ({"hidden": 8.0}, TypeError, "hidden"),
    ({"explore_eps": 1.5}, ValueError, "explore_eps"),
    ({"env_kwargs": "height"}, TypeError, "env_kwargs"),
])
def test_bad_settings_are_refused(kw, err, match):
    with pytest.raises(err, match=match):
        fqi.FQIConfig(**kw)


def test_unknown_keys_and_non_cycle_envs_are_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown FQIConfig keys.*gama"):
        fqi.FQIConfig.from_dict({"gama": 0.9})
    with pytest.raises(ValueError, match="decision='cycle'.*or decision='apex'"):
        fqi.train(fqi.FQIConfig(**{**TINY, "env_id": "LCEBalloonJumpHeight-v0",
                                   "env_kwargs": {}}), tmp_path / "r", progress=False)


def test_broken_model_folders_say_what_is_wrong(tiny_run, tmp_path):
    out, _ = tiny_run
    with pytest.raises(FileNotFoundError, match="model.json"):
        QPolicy(tmp_path)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "model.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        lce_jump_env.load_policy(broken)
    bad = tmp_path / "kind"
    bad.mkdir()
    (bad / "model.json").write_text(json.dumps({"kind": "other"}))
    with pytest.raises(ValueError, match="kind"):
        QPolicy(bad)
    nofile = tmp_path / "noweights"
    nofile.mkdir()
    (nofile / "model.json").write_text((out / "model.json").read_text())
    with pytest.raises(FileNotFoundError, match="best_q.pt"):
        lce_jump_env.load_policy(nofile)
    wrong = tmp_path / "wrong"
    wrong.mkdir()
    m = json.loads((out / "model.json").read_text())
    (wrong / "model.json").write_text(json.dumps({**m, "hidden": 16}))
    (wrong / "best_q.pt").write_bytes((out / "best_q.pt").read_bytes())
    with pytest.raises(ValueError, match="does not fit"):
        QPolicy(wrong)
    with pytest.raises(ValueError, match="observations of shape"):
        lce_jump_env.load_policy(out).forward(np.zeros(7, np.float32))


def test_evaluate_runs_a_fitted_q_folder(tiny_run, tmp_path, capsys):
    from agents import evaluate

    out, _ = tiny_run
    assert evaluate.main([str(out), "--episodes", "1", "--seed", "50000",
                          "--out", str(tmp_path / "eval")]) == 0
    printed = capsys.readouterr().out
    assert any(line.split()[:2] == ["fqi", "mean"] for line in printed.splitlines()), printed
    assert (tmp_path / "eval" / "evaluate_time.png").is_file()


def test_configs_load_flat_or_in_the_zoo_layout_and_bad_ones_are_named(tmp_path):
    z = tmp_path / "zoo.yaml"
    z.write_text("LCEBalloonJumpCycle-v0:\n  gamma: 0.9\n  levels: [-1.0, 0.0, 1.0]\n")
    cfg = fqi.FQIConfig.from_dict(fqi.load_config(str(z)))
    assert cfg.env_id == "LCEBalloonJumpCycle-v0" and cfg.gamma == 0.9 and len(cfg.levels) == 3
    flat = tmp_path / "flat.yaml"
    flat.write_text("gamma: 0.9\nrounds: 2\n")
    assert fqi.FQIConfig.from_dict(fqi.load_config(str(flat))).rounds == 2
    bad = tmp_path / "bad.yaml"
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="mapping of FQIConfig settings"):
        fqi.load_config(str(bad))
    with pytest.raises(FileNotFoundError, match="not found"):
        fqi.load_config(str(tmp_path / "missing.yaml"))
