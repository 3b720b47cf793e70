"""Speed of the env: ``python -m lce_jump_env.cli.bench_env`` prints a table.

Protocol (as EnvPool and gymnax report theirs): uniform random actions drawn beforehand, no
rendering, episodes auto-reset (warm-up included: a vector run spans a whole 800-step episode,
so its synchronised autoreset is in the average), JIT compilation excluded and reported apart,
the median of ``--repeats`` runs. Rows: the single env from ``gymnasium.make`` (with its
checker, order and time-limit wrappers) and unwrapped; the numba-batched ``VectorEnv`` and the
SB3 ``VecEnv`` adapter with ``--num-envs`` envs; ``SyncVectorEnv`` of as many single envs as
the baseline of the speed-up. A time split follows: per step, the time in the kernel (the
numba call) and outside it (actions, observations, rewards, infos, autoreset). ``--ppo`` adds Stable-Baselines3 PPO's training throughput on
the adapter next to the env's own.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from typing import Callable

import gymnasium as gym
import numpy as np

from ..version import __version__

ENV_ID = "LCEBalloonJump-v0"


STAT: Callable[[list[float]], float] = statistics.median
#: the same statistic for times (``--stat best``: the shortest)
STAT_TIME: Callable[[list[float]], float] = statistics.median


def _median_rate(run: Callable[[], int], repeats: int) -> tuple[float, float]:
    """Median (or best, ``--stat best``) of (steps per wall second, steps per CPU second)."""
    rates, cpu_rates = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        n = run()
        rates.append(n / (time.perf_counter() - t0))
        cpu_rates.append(n / max(time.process_time() - c0, 1e-9))
    return STAT(rates), STAT(cpu_rates)


def bench_single(steps: int, repeats: int, unwrapped: bool) -> tuple[float, float]:
    env = gym.make(ENV_ID)
    target = env.unwrapped if unwrapped else env
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, 1)).astype(np.float32)
    target.reset(seed=0)
    limit = env.spec.max_episode_steps

    def run() -> int:
        k = 0
        for a in actions:
            _, _, term, trunc, _ = target.step(a)
            k += 1
            if term or trunc or (unwrapped and k % limit == 0):
                target.reset()
        return steps

    return _median_rate(run, repeats)


def bench_vector(num_envs: int, batch_steps: int, repeats: int, mode: str = "vector_entry_point"
                 ) -> tuple[float, float]:
    """The numba VectorEnv (``mode="vector_entry_point"``) or Gymnasium's ``"sync"`` vector of
    single envs, under the same uniform random actions."""
    venv = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode=mode)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (batch_steps, num_envs, 1)).astype(np.float32)
    venv.reset(seed=0)

    def run() -> int:
        for a in actions:
            venv.step(a)
        return batch_steps * num_envs

    return _median_rate(run, repeats)


def _timed_kernel(core) -> list[float]:
    """Make the kernel calls of ``core`` (``run``; ``step_row0``, the single env's step) add
    their wall time to the returned cell."""
    spent = [0.0]
    run, step_row0 = core.run, core.step_row0

    def timed_run() -> None:
        t0 = time.perf_counter()
        run()
        spent[0] += time.perf_counter() - t0

    def timed_step(action: np.ndarray) -> bool:
        t0 = time.perf_counter()
        ok = step_row0(action)
        spent[0] += time.perf_counter() - t0
        return ok

    core.run = timed_run
    core.step_row0 = timed_step
    return spent


def split_single(steps: int, repeats: int) -> tuple[float, float]:
    """(us per step, us of it in the kernel) of the unwrapped single env (median of runs)."""
    env = gym.make(ENV_ID).unwrapped
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 1)).astype(np.float32)
    env.reset(seed=0)
    limit = gym.spec(ENV_ID).max_episode_steps
    spent = _timed_kernel(env.core)
    totals, kernels = [], []
    for _ in range(repeats):
        spent[0] = 0.0
        t0 = time.perf_counter()
        for k, a in enumerate(actions, 1):
            _, _, term, _, _ = env.step(a)
            if term or k % limit == 0:
                env.reset()
        totals.append((time.perf_counter() - t0) / steps * 1e6)
        kernels.append(spent[0] / steps * 1e6)
    return STAT_TIME(totals), STAT_TIME(kernels)


def split_vector(num_envs: int, batch_steps: int, repeats: int) -> tuple[float, float]:
    """(us per vector step, us of it in the kernel) of the numba ``VectorEnv``."""
    venv = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point")
    actions = np.random.default_rng(0).uniform(-1, 1, (batch_steps, num_envs, 1)).astype(np.float32)
    venv.reset(seed=0)
    spent = _timed_kernel(venv.core)
    totals, kernels = [], []
    for _ in range(repeats):
        spent[0] = 0.0
        t0 = time.perf_counter()
        for a in actions:
            venv.step(a)
        totals.append((time.perf_counter() - t0) / batch_steps * 1e6)
        kernels.append(spent[0] / batch_steps * 1e6)
    return STAT_TIME(totals), STAT_TIME(kernels)


def bench_sb3(num_envs: int, batch_steps: int, repeats: int) -> tuple[float, float]:
    from lce_jump_env.envs.vector import make_sb3_vec_env

    venv = make_sb3_vec_env(ENV_ID, n_envs=num_envs)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (batch_steps, num_envs, 1)).astype(np.float32)
    venv.seed(0)
    venv.reset()

    def run() -> int:
        for a in actions:
            venv.step(a)
        return batch_steps * num_envs

    return _median_rate(run, repeats)


def bench_sync(num_envs: int, batch_steps: int, repeats: int) -> tuple[float, float]:
    return bench_vector(num_envs, batch_steps, repeats, mode="sync")


def bench_ppo(num_envs: int, timesteps: int) -> tuple[float, float]:
    """(PPO training steps/s, share of the wall time spent in the env)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from lce_jump_env.envs.vector import make_sb3_vec_env

    class _Timed(VecEnvWrapper):
        spent = 0.0

        def reset(self):  # noqa: D102
            return self.venv.reset()

        def step_wait(self):  # noqa: D102
            t0 = time.perf_counter()
            out = self.venv.step_wait()
            _Timed.spent += time.perf_counter() - t0
            return out

        def step_async(self, actions):  # noqa: D102
            t0 = time.perf_counter()
            self.venv.step_async(actions)
            _Timed.spent += time.perf_counter() - t0

    torch.set_num_threads(2)
    venv = _Timed(make_sb3_vec_env(ENV_ID, n_envs=num_envs))
    model = PPO("MlpPolicy", venv, n_steps=max(8, 2048 // num_envs), batch_size=256,
                n_epochs=10, seed=0, device="cpu", verbose=0)
    t0 = time.perf_counter()
    model.learn(timesteps)
    wall = time.perf_counter() - t0
    return model.num_timesteps / wall, _Timed.spent / wall


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--single-steps", type=int, default=20_000)
    ap.add_argument("--batch-steps", type=int, default=800,
                    help="vector steps per run (800: one full episode, its autoreset included)")
    ap.add_argument("--sync-batch-steps", type=int, default=40)
    ap.add_argument("--stat", choices=("median", "best"), default="median",
                    help="median of the runs, or the best run (an estimate for a quiet machine)")
    ap.add_argument("--ppo", action="store_true", help="also time SB3 PPO training on the adapter")
    ap.add_argument("--ppo-timesteps", type=int, default=100_000)
    args = ap.parse_args(argv)
    global STAT, STAT_TIME
    STAT = statistics.median if args.stat == "median" else max
    STAT_TIME = statistics.median if args.stat == "median" else min

    dt = gym.spec(ENV_ID).kwargs.get("control_dt", 0.5)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    t0 = time.perf_counter()
    e = gym.make(ENV_ID)
    e.reset(seed=0)
    e.step(np.zeros(1, np.float32))
    v = gym.make_vec(ENV_ID, num_envs=args.num_envs, vectorization_mode="vector_entry_point")
    v.reset(seed=0)
    v.step(np.zeros((args.num_envs, 1), np.float32))
    jit = time.perf_counter() - t0

    rows: list[tuple[str, tuple[float, float]]] = []
    rows.append(("single env, gymnasium.make (wrapped)",
                 bench_single(args.single_steps, args.repeats, unwrapped=False)))
    rows.append(("single env, unwrapped",
                 bench_single(args.single_steps, args.repeats, unwrapped=True)))
    vec = bench_vector(args.num_envs, args.batch_steps, args.repeats)
    rows.append((f"VectorEnv (numba batch), {args.num_envs} envs", vec))
    if args.num_envs != 1:
        rows.append(("VectorEnv (numba batch), 1 env",
                     bench_vector(1, args.single_steps, args.repeats)))
    rows.append((f"SB3 VecEnv adapter, {args.num_envs} envs",
                 bench_sb3(args.num_envs, args.batch_steps, args.repeats)))
    sync = bench_sync(args.num_envs, args.sync_batch_steps, max(1, args.repeats // 2))
    rows.append((f"SyncVectorEnv of single envs, {args.num_envs} envs", sync))

    print(f"lce_jump_env {__version__}, {ENV_ID}, control_dt = {dt}, "
          f"{os.cpu_count()} cores, numba threads = {__import__('numba').get_num_threads()}, "
          f"threading layer = {__import__('numba').threading_layer()}, "
          f"load average before = {load:.2f}, {args.stat} of {args.repeats} runs")
    print(f"first-call JIT compile (single + batch kernels): {jit:.1f} s\n")
    w = max(len(r[0]) for r in rows)
    print(f"| {'setup':<{w}} | {'env steps/s':>12} | {'sim time / wall s':>17} | "
          f"{'steps per CPU s':>15} |")
    print(f"|{'-' * (w + 2)}|{'-' * 14}|{'-' * 19}|{'-' * 17}|")
    for name, (rate, cpu) in rows:
        print(f"| {name:<{w}} | {rate:>12,.0f} | {rate * dt:>17,.0f} | {cpu:>15,.0f} |")
    print(f"\nspeed-up of the numba VectorEnv over SyncVectorEnv: {vec[0] / sync[0]:.1f}x "
          f"(wall), {vec[1] / sync[1]:.1f}x (CPU)")
    print("steps per CPU s counts the CPU time of all this process's threads: on a busy "
          "machine it shows the cost that the wall-clock rate hides")
    print("\ntime split of a step (kernel: the numba call, BalloonBatch.run or .step_row0; outside: "
          "action checks, observations, rewards, infos, autoreset staging):")
    splits = [("single env, unwrapped", split_single(args.single_steps, args.repeats), "step")]
    for n in sorted({1, args.num_envs}):
        splits.append((f"VectorEnv, {n} env{'s' if n > 1 else ''}",
                       split_vector(n, args.single_steps if n == 1 else args.batch_steps,
                                    args.repeats), "vector step"))
    for name, (total, kern), unit in splits:
        print(f"  {name:<22} {total:9.1f} us per {unit}: kernel {kern:8.1f} us, outside "
              f"{total - kern:7.1f} us ({100 * (total - kern) / total:.1f} %)")
    if args.ppo:
        fps, share = bench_ppo(16, args.ppo_timesteps)
        print(f"SB3 PPO (MlpPolicy, 16 envs, CPU): {fps:,.0f} training steps/s, "
              f"env share of the wall time {100 * share:.1f}%")


if __name__ == "__main__":
    main()
