"""Evaluate a trained model on fixed seeds against the uncontrolled balloon.

    python -m agents.evaluate MODEL_DIR [--episodes 5] [--seed 30000] [--out DIR] [--video]
        (MODEL_DIR: an SB3 run or exported model, or an agents.fvi run or model folder)
    python -m agents.evaluate mpc [--env LCEBalloonJump-v0] [--candidates 128] [--episodes 5]

``mpc`` instead of a folder evaluates the model-predictive planner (:mod:`lce_jump_env.control.mpc`; for the
periodic task it targets the h = 2.505 period-1 orbit) on ``--env``.

``MODEL_DIR`` is any folder :func:`lce_jump_env.load_policy` reads (an SB3 run or exported model:
``model.zip``, ``vecnormalize.npz``, ``config.yaml``; or an ``agents.fvi`` folder); the env id
and kwargs come from it. Plots go to ``runs/eval/<name>`` unless ``--out`` says otherwise. Prints a metrics table
(per episode and the mean, controlled and uncontrolled on the same seeds) and saves
``<out>/evaluate_time.png`` (height and action over time), ``<out>/evaluate_poincare.png``
(return map of the apex heights) and, with ``--video``, an mp4 of the first episode through
Gymnasium's ``RecordVideo`` (needs moviepy).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from lce_jump_env.control.controllers import Batch, Constant, rollout
from lce_jump_env.control.tasks import task_of, task_targets

from .lib.metrics import episode_metrics

SHOWN = ("success", "returns_to_stabilise", "return_error", "apex_mean", "period", "zero_one_K",
         "control_effort", "episode_return")


def table(rows: list[tuple[str, int | str, dict[str, float]]]) -> str:
    w = max(16, max(len(k) for k in SHOWN) + 2)
    head = f"{'controller':<14}{'seed':>7}" + "".join(f"{k:>{w}}" for k in SHOWN)
    lines = [head, "-" * len(head)]
    for name, seed, m in rows:
        lines.append(f"{name:<14}{seed!s:>7}" + "".join(f"{m[k]:>{w}.4g}" for k in SHOWN))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.evaluate", description=__doc__.split("\n")[0])
    ap.add_argument("model_dir", help="a run or exported model folder (SB3, or agents.fvi), or "
                                      "'mpc' for the planner")
    ap.add_argument("--env", default="LCEBalloonJump-v0", help="env id (with 'mpc' only)")
    ap.add_argument("--candidates", type=int, default=128, help="planner candidates (with 'mpc')")
    ap.add_argument("--h-target", type=float, default=None,
                    help="apex height the planner targets (with 'mpc'; default 2.505 for the "
                         "period-1 task, none otherwise)")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--seed", type=int, default=30_000, help="first evaluation seed")
    ap.add_argument("--out", help="folder for the plots (default runs/eval/<model folder name>)")
    ap.add_argument("--trust-pickle", action="store_true",
                    help="read a vecnormalize.pkl (a pickle runs code: only for your own files)")
    ap.add_argument("--video", action="store_true", help="record the first episode (needs moviepy)")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error("--episodes must be >= 1")
    if args.model_dir == "mpc":
        return evaluate_mpc(args)
    d = Path(args.model_dir)
    from lce_jump_env.control.policies import load_policy

    try:
        policy = load_policy(d, trust_pickle=args.trust_pickle)
        check_spaces(policy)
    except (OSError, ValueError) as e:  # ModelFolderError (a ValueError): one line
        print(f"error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    env_id, env_kwargs = policy.env_id, policy.env_kwargs
    n = args.episodes
    out = Path(args.out or Path("runs") / "eval" / d.resolve().name)
    runs = {"uncontrolled": rollout(env_id, Batch(lambda: Constant(0.0, _act_dim(env_id, env_kwargs)),
                                                  n), args.seed, n, env_kwargs),
            policy.name: rollout(env_id, policy.batch(n), args.seed, n, env_kwargs)}
    kind = "planner" if policy.needs_simulator else "policy"
    report(runs, env_id, env_kwargs, f"{policy.name} ({kind}) from {d}", args.seed, out)
    if args.video:
        import gymnasium as gym
        from gymnasium.wrappers import RecordVideo

        env = RecordVideo(gym.make(env_id, render_mode="rgb_array", **env_kwargs), str(out / "video"),
                          episode_trigger=lambda i: i == 0, name_prefix=policy.name)
        obs, info = env.reset(seed=args.seed)
        policy.reset(seed=args.seed, env=env.unwrapped)
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(policy.act(obs, info).astype(np.float32))
            done = term or trunc
        env.close()
        print(f"video: {out / 'video'}")
    return 0


def _act_dim(env_id: str, env_kwargs: dict[str, Any]) -> int:
    import gymnasium as gym

    kw = {**(gym.spec(env_id).kwargs or {}), **env_kwargs}
    return 2 if kw.get("control") == "both" else 1


def check_spaces(policy: Any) -> None:
    """Raise a ``ValueError`` when a network's input or output does not fit the env it names."""
    import gymnasium as gym

    layers = getattr(policy, "layers", None)
    if layers is None:
        return
    env = gym.make(policy.env_id, **policy.env_kwargs)
    obs, _ = env.reset(seed=0)
    if policy.transform is not None:
        obs = policy.transform(obs[None])[0]
    n_in, n_out = layers[0][0].shape[1], layers[-1][0].shape[0]
    levels = getattr(policy, "levels", None)  # a categorical policy: one logit per level
    want_out = env.action_space.shape[0] if levels is None else len(levels)
    env.close()
    if n_in != obs.shape[0] or n_out != want_out:
        raise ValueError(f"{policy.folder}: the network takes {n_in} inputs and gives {n_out} "
                         f"actions, but {policy.env_id} {policy.env_kwargs or ''} observes "
                         f"{obs.shape[0]} values and takes {want_out} actions: the model was "
                         f"trained on another env")


def evaluate_mpc(args: argparse.Namespace) -> int:
    import gymnasium as gym

    from lce_jump_env.control.mpc import PERIODIC_TARGET, expert_for

    try:
        gym.spec(args.env)
    except gym.error.Error as e:
        print(f"error: unknown env id {args.env!r}: {e}", file=sys.stderr)
        return 2
    if args.video:
        print("error: --video needs a policy of one env; the planner acts on a vector env",
              file=sys.stderr)
        return 2
    if args.candidates < 1:
        print("error: --candidates must be >= 1", file=sys.stderr)
        return 2
    task = task_of(args.env, {})
    periodic = task.name == "periodic" and getattr(task, "period", 1) == 1
    h = args.h_target if args.h_target is not None else (PERIODIC_TARGET if periodic else None)
    ctrl = expert_for(args.env, {}, h, args.candidates,
                      w_pair=1.0 if task.name == "periodic" else 0.0)
    n = args.episodes
    runs = {"uncontrolled": rollout(args.env, Batch(lambda: Constant(0.0), n), args.seed, n),
            "mpc": rollout(args.env, ctrl, args.seed, n)}
    report(runs, args.env, {}, f"MPC ({args.candidates} candidates)", args.seed,
           Path(args.out or Path("runs") / "eval" / "mpc"))
    return 0


def report(runs: dict[str, Any], env_id: str, env_kwargs: dict[str, Any], what: str, seed: int,
           out: Path) -> None:
    """Print the metrics table of ``runs`` and save the time-history and return-map plots."""
    period, tol, window = task_targets(task_of(env_id, env_kwargs))
    rows = []
    for name, eps in runs.items():
        ms = []
        for e in eps:
            m = episode_metrics(e.apex, e.actions, period=period, tol=tol, window=window,
                                episode_return=e.ret, success=e.success)
            ms.append(m)
            rows.append((name, e.seed, m))
        rows.append((name, "mean", {k: float(np.nanmean([m[k] for m in ms])) if np.isfinite(
            [m[k] for m in ms]).any() else float("nan") for k in SHOWN}))
    print(f"{env_id} {env_kwargs or ''}: {what}")
    print(table(rows))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for name, eps in runs.items():
        e = eps[0]
        ax[0].plot(e.t, e.y, lw=0.7, label=name)
        ax[1].plot(e.t, e.actions, lw=0.7, label=name)
    ax[0].set_ylabel("height y")
    ax[1].set_ylabel("action a (I = I0 + band a)")
    ax[1].set_xlabel("time")
    ax[0].legend(fontsize=8)
    ax[0].set_title(f"{env_id}, seed {seed}")
    fig.tight_layout()
    fig.savefig(out / "evaluate_time.png", dpi=90)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    for name, eps in runs.items():
        h = np.concatenate([e.apex[:-1] for e in eps])
        h1 = np.concatenate([e.apex[1:] for e in eps])
        ax.scatter(h, h1, s=4, label=name)
    lim = [0, max(1.0, float(np.nanmax([e.apex.max() for eps in runs.values() for e in eps
                                        if e.apex.size])) * 1.05)]
    ax.plot(lim, lim, "k-", lw=0.5)
    ax.set_xlabel("apex height h_n")
    ax.set_ylabel("h_(n+1)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "evaluate_poincare.png", dpi=90)
    plt.close(fig)
    print(f"plots: {out / 'evaluate_time.png'}, {out / 'evaluate_poincare.png'}")


if __name__ == "__main__":
    sys.exit(main())
