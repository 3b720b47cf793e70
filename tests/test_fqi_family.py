"""Fitted Q iteration over a family of plants (agents.fqi ``plant_jitter``, ``eval_jitters``):
the sampled states are simulated on their own off-model plants, the policy's env stays the
model, a round is scored over the listed plant families, and bad settings are named."""

import json

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env  # noqa: F401
from agents import fqi
from lce_jump_env.control.qpolicy import beat_transitions
from lce_jump_env.plant import plant_of, section_columns

APEX = {"task": "height", "decision": "apex", "task_kwargs": {"w_light": 0.0, "offset": 5.0}}
TINY = dict(rounds=1, iters_first=2, iters=1, epochs=1, batch_size=256, hidden=8,
            n_random_envs=3, n_policy_envs=2, eval_episodes=2, env_kwargs=APEX)


def test_beats_of_an_off_model_snapshot_are_simulated_on_its_own_plant():
    """The snapshot of a +-5 % env carries each env's plant: the beats ``beat_transitions``
    simulates are what that env steps, and not what the nominal model would do from the same
    states."""
    cols = section_columns("apex")
    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=4, vectorization_mode="vector_entry_point",
                        param_jitter=0.05, **APEX)
    venv.reset(seed=11)
    for _ in range(5):
        venv.step(np.ones((4, 1), np.float32))
    core = plant_of(venv, "test")
    snap = core.snapshot()
    nominal = core.config.plant.params.as_array()
    assert not np.allclose(snap["P"], nominal)  # the plants are off the model
    levels = np.array([-1.0, 1.0])
    d = beat_transitions(snap, core.config, levels, rows=3)
    nom = {**snap, "P": np.tile(nominal, (4, 1)), "PB": np.tile(nominal, (4, 1))}
    d_nom = beat_transitions(nom, core.config, levels, rows=3)
    _, r, *_ = venv.step(np.full((4, 1), 1.0, np.float32))
    np.testing.assert_array_equal(core.section_state(cols=cols), d["Xn"][:, 1])
    np.testing.assert_array_equal(r, d["reward"][:, 1])
    assert np.abs(d_nom["Xn"] - d["Xn"]).max() > 1e-6
    venv.close()


def test_the_family_collects_on_jittered_plants_and_the_policy_keeps_the_model():
    cfg = fqi.FQIConfig(**TINY, plant_jitter=0.05)
    assert fqi._train_kwargs(cfg) == {**APEX, "param_jitter": 0.05}
    assert fqi._train_kwargs(fqi.FQIConfig(**TINY)) == APEX  # no jitter: the options as given
    # the first decision's state of each collecting env is that of a +-5 % env on the same seed
    seed = 7
    data = fqi._collect(cfg, 3, seed)
    venv = gym.make_vec("LCEBalloonJumpCycle-v0", num_envs=3, vectorization_mode="vector_entry_point",
                        param_jitter=0.05, **APEX)
    venv.reset(seed=seed)
    first = plant_of(venv, "test").section_state(cols=section_columns("apex"))
    venv.close()
    np.testing.assert_array_equal(data["X"][:3], first)
    nominal = fqi._collect(fqi.FQIConfig(**TINY), 3, seed)
    assert np.abs(nominal["X"][:3] - first).max() > 1e-6


def test_a_family_run_scores_each_plant_family_and_exports_a_nominal_policy(tmp_path):
    out = tmp_path / "fam"
    meta = fqi.train(fqi.FQIConfig(**TINY, plant_jitter=0.05, eval_jitters=[0.0, 0.05]), out,
                     progress=False)
    row = meta["rounds"][0]
    parts = row["eval_by_jitter"]
    assert set(parts) == {"0", "0.05"}
    assert row["eval"] == pytest.approx(np.mean(list(parts.values())), abs=1e-4)
    # the same policy on the same seeds: the nominal part is the run's own nominal evaluation
    from agents.lib.episodes import run_episodes

    pol = lce_jump_env.load_policy(out)
    seeds = list(range(50_000, 50_002))
    assert parts["0"] == round(float(np.nanmean([o.apex_mean for o in run_episodes(pol, seeds)])), 4)
    assert parts["0.05"] == round(float(np.nanmean(
        [o.apex_mean for o in run_episodes(pol, seeds, env_kwargs={"param_jitter": 0.05})])), 4)
    # the policy is for the model's env (no jitter in its options); the config keeps the family
    assert (pol.env_id, pol.env_kwargs) == ("LCEBalloonJumpHeightApex-v0", {})
    conf = json.loads((out / "config.json").read_text())
    assert conf["plant_jitter"] == 0.05 and conf["eval_jitters"] == [0.0, 0.05]
    # resumable with the same settings read back from the JSON; other jitters are other runs
    again = fqi.FQIConfig.from_dict(conf)
    assert fqi.train(again, out, progress=False)["rounds"] == meta["rounds"]
    with pytest.raises(ValueError, match="other settings"):
        fqi.train(fqi.FQIConfig(**TINY, plant_jitter=0.02, eval_jitters=(0.0, 0.05)), out,
                  progress=False)


def test_the_default_scores_the_nominal_plant_alone(tmp_path):
    cfg = fqi.FQIConfig(**TINY)
    assert cfg.plant_jitter == 0.0 and cfg.eval_jitters == (0.0,)
    meta = fqi.train(cfg, tmp_path / "nom", progress=False)
    assert "eval_by_jitter" not in meta["rounds"][0]  # the meta of existing configs as before


@pytest.mark.parametrize("kw, err, match", [
    ({"plant_jitter": 0.5}, ValueError, "plant_jitter.*< 0.5"),
    ({"plant_jitter": -0.01}, ValueError, "plant_jitter"),
    ({"plant_jitter": "5%"}, TypeError, "plant_jitter"),
    ({"plant_jitter": 0.05, "env_kwargs": {**APEX, "param_jitter": 0.05}}, ValueError, "once"),
    ({"eval_jitters": ()}, ValueError, "eval_jitters"),
    ({"eval_jitters": (0.0, 0.0)}, ValueError, "repeats"),
    ({"eval_jitters": (0.0, 0.7)}, ValueError, "eval_jitters.*< 0.5"),
    ({"eval_jitters": 0.05}, ValueError, "eval_jitters"),
])
def test_bad_family_settings_are_refused(kw, err, match):
    with pytest.raises(err, match=match):
        fqi.FQIConfig(**{**TINY, **kw})


def test_the_family_config_loads():
    cfg = fqi.FQIConfig.from_dict(fqi.load_config("configs/fqi_height_apex_family.yaml"))
    assert cfg.plant_jitter == 0.05 and cfg.eval_jitters == (0.0, 0.05)
    assert cfg.env_kwargs["decision"] == "apex"
