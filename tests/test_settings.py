"""The env's settings as records by concern: the flat kwargs facade puts every option into
exactly one record field, and the plant is built from its own configuration record."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import pickle

import numpy as np
import pytest

import lce_jump_env  # noqa: F401 - the registrations
from lce_jump_env import plant as plant_module
from lce_jump_env.envs.core import (OPTIONS, ActuatorSettings, DecisionSettings, EnvSettings,
                                    StartSettings)
from lce_jump_env.envs.tasks import Task
from lce_jump_env.params import BalloonParams
from lce_jump_env.plant import (BalloonBatch, PlantConfig, PlantSettings, SensorSettings,
                                SolverSettings)

RECORDS = {"actuator": ActuatorSettings, "decision": DecisionSettings, "start": StartSettings,
           "sensor": SensorSettings, "plant": PlantSettings, "solver": SolverSettings}

#: a value other than the default for every option but the task's (which make the task record)
CHANGED = {
    "control": "both", "intensity_band": 0.04, "radius_band": 0.03, "action_levels": 5,
    "decision": "cycle", "control_dt": 0.25, "max_cycle_time": 15.0, "n_obs_apexes": 6,
    "init_noise": 0.02, "warmup": 30.0, "start_state": (1.5, 0.0, 1.0, 0.0, 0.1),
    "start_noise": 0.0, "obs_noise": 1e-3, "observe_phi": False, "event_jitter": 0.0,
    "params": {"E": 1.1 * BalloonParams().E}, "param_ranges": {"I": (0.50, 0.52)},
    "param_jitter": 0.01, "drift": 0.01, "rtol": 1e-7, "atol": 1e-9,
}


def _leaves(s: EnvSettings) -> dict[tuple[str, str], object]:
    """Every field of every record but the task's, by (record, field)."""
    return {(r, f.name): getattr(getattr(s, r), f.name)
            for r in RECORDS for f in dataclasses.fields(getattr(s, r))}


def test_the_table_covers_every_keyword_of_the_facade_once():
    kw = list(inspect.signature(EnvSettings.from_kwargs).parameters)
    assert sorted(kw) == sorted(OPTIONS)
    # every record field is the place of exactly one option (the task record of two)
    places = [OPTIONS[k] for k in OPTIONS if OPTIONS[k][0] != "task"]
    assert len(places) == len(set(places))
    fields = {(r, f.name) for r, cls in RECORDS.items() for f in dataclasses.fields(cls)}
    assert set(places) == fields
    assert {OPTIONS["task"], OPTIONS["task_kwargs"]} == {("task", None)}
    assert [f.name for f in dataclasses.fields(EnvSettings) if f.init] == \
        ["task", *RECORDS]


@pytest.mark.parametrize("name", sorted(CHANGED))
def test_every_option_lands_in_its_one_field(name):
    base = EnvSettings.from_kwargs()
    kw = {name: CHANGED[name]}
    if name == "start_noise":  # start_noise perturbs a given start
        base = EnvSettings.from_kwargs(start_state=CHANGED["start_state"])
        kw = {"start_state": CHANGED["start_state"], "start_noise": 0.01}
    if name == "event_jitter":  # late decisions at events only
        base = EnvSettings.from_kwargs(decision="cycle")
        kw = {"decision": "cycle", "event_jitter": 0.1}
    s = EnvSettings.from_kwargs(**kw)
    a, b = _leaves(base), _leaves(s)
    changed = [k for k in a if not np.array_equal(np.asarray(a[k], dtype=object),
                                                  np.asarray(b[k], dtype=object))]
    assert changed == [OPTIONS[name]]
    assert s.task == base.task
    assert s.option(name) == b[OPTIONS[name]]


def test_the_task_options_make_the_task_record():
    s = EnvSettings.from_kwargs(task="periodic", task_kwargs={"period": 2})
    assert isinstance(s.task, Task) and s.task.lag == 2
    assert s.option("task") is s.task and s.option("task_kwargs") is s.task
    assert _leaves(s) == _leaves(EnvSettings.from_kwargs())


def test_the_records_are_frozen_and_the_settings_pickle():
    s = EnvSettings.from_kwargs(**{k: v for k, v in CHANGED.items()
                                   if k not in ("decision", "event_jitter")})
    for r in ("task", *RECORDS):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(getattr(s, r), dataclasses.fields(getattr(s, r))[0].name, None)
    t = pickle.loads(pickle.dumps(s))
    assert t == s
    np.testing.assert_array_equal(t.plant_config.cfg, s.plant_config.cfg)


def test_unknown_options_are_named():
    with pytest.raises(TypeError, match=r"unknown argument\(s\) \['noise'\]"):
        EnvSettings.check_names({"noise": 0.1}, "the env")
    with pytest.raises(KeyError, match="unknown option 'noise'"):
        EnvSettings.from_kwargs().option("noise")


def test_the_plant_builds_from_its_own_record():
    s = EnvSettings.from_kwargs(decision="cycle", obs_noise=1e-3, param_jitter=0.01)
    pc = s.plant_config
    assert isinstance(pc, PlantConfig)
    assert pc.plant is s.plant and pc.sensor is s.sensor and pc.solver is s.solver
    assert (pc.decision, pc.act_dim, pc.obs_dim) == ("cycle", 1, s.decision.obs_dim)
    b = BalloonBatch(3, pc)
    assert b.config is pc and b.OBS.shape == (3, s.decision.obs_dim)
    np.testing.assert_array_equal(b.PB[0], s.plant.params.as_array())
    assert b.clone([0], 2).config is pc
    # the env's settings are not the plant's configuration
    with pytest.raises(TypeError, match="BalloonBatch is configured by a PlantConfig"):
        BalloonBatch(1, s)
    # and the plant's module knows nothing of the envs
    tree = ast.parse(inspect.getsource(plant_module))
    imported = [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    imported += [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    assert not [m for m in imported if m.startswith(("envs", "lce_jump_env.envs"))], imported


def test_a_plant_config_of_its_own_records_steps_like_the_env():
    """A PlantConfig put together from records (dataclasses.replace of the env's) steps as
    the env's does: the plant reads nothing but its record."""
    import gymnasium as gym

    env = gym.make("LCEBalloonJump-v0")
    obs, _ = env.reset(seed=3)
    core = env.unwrapped.core
    pc = dataclasses.replace(core.config)
    twin = BalloonBatch(1, pc)
    twin.restore(core.snapshot(), slice(None))
    a = np.array([0.3], np.float32)
    env.step(a)
    twin.step(a)
    np.testing.assert_array_equal(twin.states(), core.states())


@pytest.mark.parametrize("kw", [{}, {"control": "both", "decision": "apex", "n_obs_apexes": 3},
                                {"control": "painting_radius", "decision": "cycle",
                                 "task": "chaotic"}])
def test_the_plant_config_reads_what_the_records_say(kw):
    s = EnvSettings.from_kwargs(**kw)
    pc = s.plant_config
    assert pc.decision == s.decision.mode
    assert pc.act_dim == s.actuator.act_dim
    assert (pc.n_obs_apexes, pc.obs_dim) == (s.decision.n_obs_apexes, s.decision.obs_dim)
    assert pc.period_tol == getattr(s.task, "tol", 0.02)
    assert pc.term_names == tuple(s.task.term_names)
