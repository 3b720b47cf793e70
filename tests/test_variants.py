"""The registered ids come from one table of axes, their names from the axes' words."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env  # noqa: F401  (registers the envs)
from lce_jump_env.envs.variants import AXES, AXES_OF, REGISTERED, VARIANTS, variant_id, variant_kwargs


@pytest.mark.nojit
def test_every_id_is_its_axes_and_its_name_says_what_varies():
    assert len(VARIANTS) == len(REGISTERED) == len(set(VARIANTS))
    for env_id, axes in AXES_OF.items():
        assert variant_id(**axes) == env_id
        spec = gym.spec(env_id)
        assert spec.kwargs == VARIANTS[env_id][0] == variant_kwargs(**axes)
        for axis, value in axes.items():
            word = AXES[axis][value][0]  # "" for a default
            near_beat = axis == "decision" and value == "cycle" and axes["start"] != "chaos"
            assert word in env_id or near_beat  # a start near the orbit decides once per beat
    assert variant_id("periodic", "intensity", "fixed", "chaos") == "LCEBalloonJump-v0"
    assert variant_id("periodic", "intensity", "apex", "hold") == "LCEBalloonJumpApexHold-v0"
    assert variant_id("periodic", "intensity", "cycle", "hold") == "LCEBalloonJumpHold-v0"
    with pytest.raises(KeyError):
        variant_id("periodic", "intensity", "sometimes", "chaos")
    with pytest.raises(ValueError, match="decides at events"):
        variant_kwargs("periodic", "intensity", "fixed", "hold")


@pytest.mark.parametrize("new, old, kw", [
    ("LCEBalloonJumpApex-v0", "LCEBalloonJumpCycle-v0", {"decision": "apex"}),
    ("LCEBalloonJumpPeriod2Cycle-v0", "LCEBalloonJumpCycle-v0", {"task_kwargs": {"period": 2}}),
    ("LCEBalloonJumpHeightCycle-v0", "LCEBalloonJumpCycle-v0", {"task": "height"}),
    ("LCEBalloonJumpHeightApex-v0", "LCEBalloonJumpCycle-v0", {"task": "height", "decision": "apex"}),
    ("LCEBalloonJumpApexHold-v0", "LCEBalloonJumpHold-v0", {"decision": "apex"}),
    ("LCEBalloonJumpApexCapture-v0", "LCEBalloonJumpCapture-v0", {"decision": "apex"}),
])
def test_a_new_id_is_the_override_it_names(new, old, kw):
    """The ids registered in 0.2.0 are the overrides the benchmark used, bit for bit."""
    a, b = gym.make(new), gym.make(old, **kw)
    assert a.spec.max_episode_steps == b.spec.max_episode_steps
    oa, _ = a.reset(seed=4)
    ob, _ = b.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(25):
        np.testing.assert_array_equal(oa, ob)
        act = rng.uniform(-1, 1, a.action_space.shape).astype(np.float32)
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
        assert ra == rb


@pytest.mark.nojit
def test_the_manual_lists_every_registered_id_with_its_episode_steps():
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "env.md").read_text()
    text = text.split("## Registered variants", 1)[1].split("\n## ", 1)[0]
    rows = {line.split("|")[1].strip().strip("`"): line for line in text.splitlines()
            if line.startswith("| `LCEBalloonJump")}
    for env_id, (_, steps) in VARIANTS.items():
        assert env_id in rows, env_id
        assert rows[env_id].rstrip().endswith(f"| {steps} |"), rows[env_id]
