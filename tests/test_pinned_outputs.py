"""Pinned outputs of every registered env: the speed work on the batch core must not change
one bit of what the envs return (observations, rewards, terminations, infos), single or batched.

Each digest hashes 150 steps of ``gymnasium.make(env_id)`` (episodes of 60 steps, so resets are
in) and 60 steps of a 3-env ``LCEBalloonJumpVectorEnv`` (episodes of 25 steps: autoresets),
under seeded random actions in [-1.2, 1.2] (clipping included). The digests were taken from
main at f507936, before the speed work. They depend on the floating point of the platform
(x86-64, glibc's libm, numba 0.68); on another platform compare against a run of the
previous commit there instead.
"""

from __future__ import annotations

import hashlib

import gymnasium as gym
import numpy as np
import pytest

import lce_jump_env  # noqa: F401  (registers the envs)
from lce_jump_env.envs.variants import VARIANTS
from lce_jump_env.envs.vector import LCEBalloonJumpVectorEnv

DIGESTS = {
    'LCEBalloonJump-v0': '7472675eac428a30',
    'LCEBalloonJumpPeriod2-v0': '0f43f2e683b10cfe',
    'LCEBalloonJumpCycle-v0': 'a9d06aa472c72314',
    'LCEBalloonJumpCoating-v0': 'dc34ecb2594937cf',
    'LCEBalloonJumpDual-v0': 'f50872ed5309cd4b',
    'LCEBalloonJumpHeight-v0': '3d02c986e76712f9',
    'LCEBalloonJumpChaotic-v0': '9bb6992b421eb871',
    'LCEBalloonJumpTargetHeight-v0': '674c37c7ea4fc4bc',
    'LCEBalloonJumpHold-v0': '67d2ec19421c51b8',
    'LCEBalloonJumpCapture-v0': 'bf57deb62fb0262a',
    # 0.2.0: the variants where the benchmark's results live (each equal to its former
    # override of Cycle-v0, Hold-v0 or Capture-v0: tests/test_variants.py)
    'LCEBalloonJumpApex-v0': 'd70d35e3c8e9db6b',
    'LCEBalloonJumpPeriod2Cycle-v0': '8d469c7c914d200a',
    'LCEBalloonJumpHeightCycle-v0': 'aeee3290702eff4b',
    'LCEBalloonJumpHeightApex-v0': 'a190c01a32a93c6c',
    'LCEBalloonJumpApexHold-v0': '52efcefc447c91eb',
    'LCEBalloonJumpApexCapture-v0': '79ecd4f844c0bd5e',
}


def _feed(h, x) -> None:
    if isinstance(x, np.ndarray):
        h.update(f"a{x.dtype.str}{x.shape}".encode())
        if x.dtype == object:
            for v in x.ravel():
                _feed(h, v)
        else:
            h.update(np.ascontiguousarray(x).tobytes())
    elif isinstance(x, dict):
        for k, v in x.items():
            h.update(f"k{k}".encode())
            _feed(h, v)
    elif isinstance(x, (tuple, list)):
        h.update(f"l{len(x)}".encode())
        for v in x:
            _feed(h, v)
    elif isinstance(x, (float, np.floating)):
        h.update(b"f" + np.float64(x).tobytes())
    else:
        h.update(f"{type(x).__name__}{x!r}".encode())


def _digest(env_id: str) -> str:
    h = hashlib.sha256()
    env = gym.make(env_id, max_episode_steps=60)
    rng = np.random.default_rng(0)
    _feed(h, env.reset(seed=1))
    for _ in range(150):
        out = env.step(rng.uniform(-1.2, 1.2, env.action_space.shape).astype(np.float32))
        _feed(h, out)
        if out[2] or out[3]:
            _feed(h, env.reset())
    spec = gym.spec(env_id)
    venv = LCEBalloonJumpVectorEnv(num_envs=3, max_episode_steps=25, **spec.kwargs)
    _feed(h, venv.reset(seed=2))
    for _ in range(60):
        _feed(h, venv.step(rng.uniform(-1.2, 1.2, venv.action_space.shape).astype(np.float32)))
    return h.hexdigest()[:16]


def test_every_variant_is_pinned():
    assert sorted(DIGESTS) == sorted(VARIANTS)


@pytest.mark.parametrize("env_id", sorted(VARIANTS))
def test_outputs_are_bit_identical_to_the_pinned_digest(env_id):
    assert _digest(env_id) == DIGESTS[env_id]
