"""A reverse start-state curriculum for the periodic task (Florensa et al., CoRL 2017).

    python -m agents.curriculum --env LCEBalloonJumpCycle-v0 --episodes 32 --out runs/pool.npz
    python -m agents.train --algo ppo --env LCEBalloonJumpCycle-v0 \\
        --config configs/ppo_period1_curriculum.yaml --curriculum runs/pool.npz

Stabilising a period-1 orbit out of chaos asks a policy for two things at once: to hold an
unstable orbit, and to find its way onto it. Trained from the chaotic start alone PPO meets the
orbit too rarely to learn either. The curriculum starts episodes where the task is easy first:
on the states of model-predictive episodes (:class:`lce_jump_env.control.mpc.MPCController`, on seeds apart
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
from pathlib import Path
from typing import Any

import numpy as np

from lce_jump_env.control.mpc import PERIODIC_TARGET, expert_for

#: first seed of the pool's MPC episodes (training 0.., evaluation 10000.., benchmark 20000..)
POOL_SEED = 40_000


def collect_pool(env_id: str, n: int, seed: int = POOL_SEED, candidates: int = 64,
                 h_target: float = PERIODIC_TARGET, env_kwargs: dict[str, Any] | None = None,
                 progress: bool = True) -> dict[str, np.ndarray]:
    """States of ``n`` MPC episodes and, for each, the beats until its episode captured the
    orbit (``is_success`` from then to the end; 0 on the orbit, -1: never captured)."""
    import gymnasium as gym
    from tqdm import tqdm

    kw = dict(env_kwargs or {})
    steps = int(gym.spec(env_id).max_episode_steps)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    obs, info = venv.reset(seed=seed)
    expert = expert_for(env_id, kw, h_target, candidates)
    expert.attach(venv)
    expert.reset(list(range(seed, seed + n)))
    S, succ = [], []
    for _ in tqdm(range(steps), desc="MPC episodes", disable=not progress, leave=False):
        S.append(venv.core.states())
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
