"""A reverse start-state curriculum for the periodic task (Florensa et al., CoRL 2017).

    python -m agents.curriculum --env LCEBalloonJumpCycle-v0 --episodes 32 --out runs/pool.npz
    python -m agents.train --algo ppo --env LCEBalloonJumpCycle-v0 \\
        --config configs/ppo_period1_curriculum.yaml --curriculum runs/pool.npz

Stabilising a period-1 orbit out of chaos asks a policy for two things at once: to hold an
unstable orbit, and to find its way onto it. Trained from the chaotic start alone PPO meets the
orbit too rarely to learn either. The curriculum starts episodes where the task is easy first:
on the states of model-predictive episodes (:class:`agents.mpc.MPCController`, on seeds apart
from training and evaluation), ``d`` beats before that episode captured the orbit, with the
allowed ``d`` growing from 0 to ``max_depth`` over the first ``ramp`` of training; a fraction
``p_default`` of the episodes always starts from the task's own start (chaos). The expert only
chooses where episodes start: every action is the policy's, and the reward is the env's.
Evaluation (``EvalCallback``, the benchmark) uses the task's own start only.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .mpc import PERIODIC_TARGET

#: first seed of the pool's MPC episodes (training 0.., evaluation 10000.., benchmark 20000..)
POOL_SEED = 40_000


def collect_pool(env_id: str, n: int, seed: int = POOL_SEED, candidates: int = 64,
                 h_target: float = PERIODIC_TARGET, env_kwargs: dict[str, Any] | None = None,
                 progress: bool = True) -> dict[str, np.ndarray]:
    """States of ``n`` MPC episodes and, for each, the beats until its episode captured the
    orbit (``is_success`` from then to the end; 0 on the orbit, -1: never captured)."""
    import gymnasium as gym
    from tqdm import tqdm

    from .imitate import expert_for

    kw = dict(env_kwargs or {})
    steps = int(gym.spec(env_id).max_episode_steps)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    obs, info = venv.reset(seed=seed)
    expert = expert_for(env_id, kw, h_target, candidates)
    expert.attach(venv)
    expert.reset(list(range(seed, seed + n)))
    S, succ = [], []
    for _ in tqdm(range(steps), desc="MPC episodes", disable=not progress, leave=False):
        S.append(venv.core.S.copy())
        a = expert.act_batch(obs, [])
        obs, r, term, trunc, info = venv.step(a.astype(np.float32))
        succ.append(np.asarray(info["is_success"], bool))
    venv.close()
    S, succ = np.array(S), np.array(succ)  # (T, n, 5), (T, n)
    T = succ.shape[0]
    btc = np.full((T, n), -1, dtype=np.int64)
    for i in range(n):
        bad = np.flatnonzero(~succ[:, i])
        first = 0 if bad.size == 0 else bad[-1] + 1  # is_success from here to the end
        if first < T:
            btc[:, i] = np.maximum(first - np.arange(T), 0)
    return {"states": S.reshape(-1, 5), "beats_to_capture": btc.ravel(),
            "captured": (btc[-1] == 0), "env_id": np.array(env_id)}


@dataclass
class StartSampler:
    """Reset options for the SB3 adapter's ``reset_options_fn``: a pool state at most
    ``depth`` beats before capture, or (probability ``p_default``) the task's own start."""

    states: np.ndarray
    beats: np.ndarray
    max_depth: int = 60
    ramp: float = 0.6
    p_default: float = 0.2
    seed: int = 0
    progress: float = 0.0

    def __post_init__(self) -> None:
        ok = self.beats >= 0
        if not ok.any():
            raise ValueError("the start-state pool has no captured episode: collect more")
        self.states, self.beats = self.states[ok], self.beats[ok]
        order = np.argsort(self.beats, kind="stable")
        self.states, self.beats = self.states[order], self.beats[order]
        self.levels = np.unique(self.beats)
        self.rng = np.random.default_rng(self.seed)

    @classmethod
    def load(cls, path: str | Path, **kw: Any) -> "StartSampler":
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"no start-state pool {str(p)!r}; make one with "
                                    f"python -m agents.curriculum --out {p}")
        d = np.load(p)
        return cls(d["states"], d["beats_to_capture"], **kw)

    @property
    def depth(self) -> int:
        return int(round(self.max_depth * min(1.0, self.progress / self.ramp)))

    def __call__(self, i: int) -> dict[str, Any] | None:
        """Options of the next start of env ``i``: first a number of beats before capture,
        uniform over the levels present up to ``depth`` (most pool states lie on the orbit
        after capture: drawing states uniformly would rarely start before it), then a state
        of that level."""
        if self.rng.random() < self.p_default:
            return None
        levels = self.levels[self.levels <= self.depth]
        b = levels[int(self.rng.integers(levels.size))]
        lo, hi = np.searchsorted(self.beats, [b, b + 1])
        k = int(self.rng.integers(lo, hi))
        return {"state": self.states[k].tolist(), "warmup": 0.0}


def make_callback(sampler: StartSampler, total: int):
    """An SB3 callback that advances ``sampler.progress`` and logs ``curriculum/depth``."""
    from stable_baselines3.common.callbacks import BaseCallback

    class CurriculumCallback(BaseCallback):
        def _on_rollout_start(self) -> None:
            sampler.progress = self.model.num_timesteps / max(total, 1)
            self.logger.record("curriculum/depth", sampler.depth)

        def _on_step(self) -> bool:
            return True

    return CurriculumCallback()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.curriculum", description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="LCEBalloonJumpCycle-v0")
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--candidates", type=int, default=64)
    ap.add_argument("--seed", type=int, default=POOL_SEED)
    ap.add_argument("--out", required=True, help="the pool file (.npz) to write")
    ap.add_argument("--no-progress-bar", action="store_true")
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.candidates < 1:
        ap.error("--episodes and --candidates must be >= 1")
    t0 = time.time()
    pool = collect_pool(args.env, args.episodes, args.seed, args.candidates,
                        progress=not args.no_progress_bar)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, **pool, wall_seconds=time.time() - t0)
    print(f"{int(pool['captured'].sum())} of {args.episodes} MPC episodes captured the orbit; "
          f"{int((pool['beats_to_capture'] >= 0).sum())} start states in {out} "
          f"({time.time() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
