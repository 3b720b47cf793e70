"""Train SB3 PPO or SAC on the batched balloon env.

    python -m agents.train --algo ppo --env LCEBalloonJump-v0 [--task periodic|chaotic|height|target_height]
        [--config configs/ppo.yaml] [--total-timesteps N] [--seed S] [--n-envs N] [--run-dir DIR]
    python -m agents.train --resume DIR [--total-timesteps N]

The env is the numba-batched SB3 adapter (:func:`lce_jump_env.vector.make_sb3_vec_env`), wrapped
in ``VecMonitor`` and, where the config says so, ``VecNormalize``. Evaluation every
``--eval-freq`` steps on fixed seeds (``EVAL_SEED``, apart from the training seeds) through
``EvalCallback`` plus the chaos metrics of :mod:`agents.callbacks`; TensorBoard logs, checkpoints
and a progress bar. Ctrl-C saves the model and the normaliser; ``--resume`` continues a run from
its folder, keeping the step count.

A run folder holds ``config.yaml`` (the resolved RL Zoo block), ``command.txt``, ``meta.json``
(package version, git commit, library versions, wall time, status), ``model.zip``,
``vecnormalize.pkl``, ``eval/`` (``evaluations.npz``, ``chaos_metrics.jsonl``), ``best/``,
``checkpoints/`` and ``tb/``. ``--export DIR`` copies the best model (or the final one), its
normaliser and the run's records to ``DIR`` (how ``agents/models/`` is made).
"""

from __future__ import annotations

import argparse
import json
import platform
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import yaml

import lce_jump_env
from lce_jump_env.tasks import make_task

from .config import ALGOS, ConfigError, TrainConfig, algo_class, load_config

#: first seed of the evaluation episodes (training envs use ``seed .. seed + n_envs - 1``)
EVAL_SEED = 10_000


def task_of(env_id: str, env_kwargs: dict[str, Any]):
    """The :class:`~lce_jump_env.tasks.Task` an env id with ``env_kwargs`` builds."""
    import gymnasium as gym

    try:
        spec = gym.spec(env_id)
    except gym.error.Error as e:
        raise ConfigError(f"unknown env id {env_id!r}: {e}") from None
    kw = {**(spec.kwargs or {}), **env_kwargs}
    return make_task(kw.get("task", "periodic"), kw.get("task_kwargs"))


def task_targets(task) -> tuple[int, float, int]:
    """``(period, tol, window)`` the chaos metrics of ``task`` use."""
    return int(getattr(task, "period", 1)), float(getattr(task, "tol", 0.05)), \
        int(getattr(task, "window", 10))


def git_commit() -> str:
    root = Path(lce_jump_env.__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    if out.returncode != 0:
        return "unknown"
    return out.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


def make_envs(cfg: TrainConfig, seed: int, n_eval_envs: int, run: Path):
    """``(train_env, eval_env, recorder)``: the batched training env and the evaluation env."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from lce_jump_env.vector import make_sb3_vec_env

    from .callbacks import ChaosRecorder

    task = task_of(cfg.env_id, cfg.env_kwargs)
    keys = ("episode_mean_apex_height", "episode_period") + (("is_success",) if task.has_success else ())
    from .features import wrap_vec_env

    venv = make_sb3_vec_env(cfg.env_id, n_envs=cfg.n_envs, **cfg.env_kwargs)
    venv.seed(seed)
    venv = VecMonitor(wrap_vec_env(venv, cfg.vec_env_wrapper), str(run / "monitor.csv"),
                      info_keywords=keys)
    eval_venv = wrap_vec_env(make_sb3_vec_env(cfg.env_id, n_envs=n_eval_envs, info_keys="all",
                                              **cfg.env_kwargs), cfg.vec_env_wrapper)
    period, tol, window = task_targets(task)
    recorder = ChaosRecorder(VecMonitor(eval_venv), seed=EVAL_SEED, period=period, tol=tol,
                             window=window)
    eval_env = recorder
    if cfg.normalize is not None:
        kw = dict(cfg.normalize)
        kw.setdefault("gamma", cfg.algo_kwargs.get("gamma", 0.99))
        vn_path = run / "vecnormalize.pkl"
        if vn_path.is_file():  # resuming
            venv = VecNormalize.load(str(vn_path), venv)
            venv.training = True
        else:
            venv = VecNormalize(venv, **kw)
        eval_env = VecNormalize(recorder, training=False, norm_obs=kw.get("norm_obs", True),
                                norm_reward=False, clip_obs=kw.get("clip_obs", 10.0))
    return venv, eval_env, recorder


def save_run(model, run: Path) -> None:
    """Save the model, its normaliser and (SAC) its replay buffer into ``run``."""
    from stable_baselines3.common.vec_env import VecNormalize

    from .callbacks import find_wrapper

    model.save(str(run / "model.zip"))
    vn = find_wrapper(model.get_env(), VecNormalize)
    if vn is not None:
        vn.save(str(run / "vecnormalize.pkl"))
    if hasattr(model, "save_replay_buffer"):
        model.save_replay_buffer(str(run / "replay_buffer.pkl"))


def export(run: Path, dest: Path) -> Path:
    """Copy the best (else the final) model of ``run`` with its normaliser and records to ``dest``."""
    dest.mkdir(parents=True, exist_ok=True)
    best = run / "best" / "best_model.zip"
    src_model, src_vn = (best, run / "best" / "vecnormalize.pkl") if best.is_file() \
        else (run / "model.zip", run / "vecnormalize.pkl")
    algo = yaml.safe_load((run / "config.yaml").read_text())["algo"]
    model = algo_class(algo).load(str(src_model), device="cpu")
    model.tensorboard_log = None  # no machine paths in a shared model file
    model.save(str(dest / "model.zip"))
    if src_vn.is_file():
        shutil.copy(src_vn, dest / "vecnormalize.pkl")
    for name in ("config.yaml", "command.txt", "meta.json"):
        shutil.copy(run / name, dest / name)
    (dest / "source.txt").write_text(f"{src_model.relative_to(run)} of the run\n")
    for name in ("evaluations.npz", "chaos_metrics.jsonl"):
        if (run / "eval" / name).is_file():
            shutil.copy(run / "eval" / name, dest / name)
    return dest


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m agents.train", description=__doc__.split("\n")[0])
    ap.add_argument("--algo", choices=ALGOS, help="ppo or sac")
    ap.add_argument("--env", default="LCEBalloonJump-v0", help="registered env id")
    ap.add_argument("--task", choices=["periodic", "chaotic", "height", "target_height"],
                    help="override the env id's task")
    ap.add_argument("--config", help="YAML file (RL Zoo layout); default configs/<algo>.yaml")
    ap.add_argument("--total-timesteps", type=int, help="override n_timesteps")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-envs", type=int, help="override n_envs")
    ap.add_argument("--run-dir", help="run folder (default runs/<algo>_<env>_<task>_s<seed>_<time>)")
    ap.add_argument("--resume", metavar="RUN_DIR", help="continue the run in this folder")
    ap.add_argument("--curriculum", metavar="POOL",
                    help="start-state pool (python -m agents.curriculum): reverse curriculum")
    ap.add_argument("--curriculum-depth", type=int, default=60,
                    help="curriculum: largest number of beats before capture a start may lie")
    ap.add_argument("--curriculum-default", type=float, default=0.2,
                    help="curriculum: fraction of episodes from the task's own start")
    ap.add_argument("--eval-freq", type=int, default=20_000, help="env steps between evaluations")
    ap.add_argument("--eval-episodes", type=int, default=8)
    ap.add_argument("--n-eval-envs", type=int, default=4)
    ap.add_argument("--checkpoint-freq", type=int, default=50_000, help="env steps between checkpoints")
    ap.add_argument("--export", metavar="DIR", help="copy the best model and its records here at the end")
    ap.add_argument("--torch-threads", type=int, default=1)
    ap.add_argument("--no-progress-bar", action="store_true")
    ap.add_argument("--verbose", type=int, default=0)
    args = ap.parse_args(argv)
    if args.resume is None and args.algo is None:
        ap.error("--algo is required (or --resume RUN_DIR)")
    for name in ("total_timesteps", "n_envs", "eval_freq", "eval_episodes", "n_eval_envs",
                 "checkpoint_freq"):
        v = getattr(args, name)
        if v is not None and v < 1:
            ap.error(f"--{name.replace('_', '-')} must be >= 1, got {v}")
    return args


def resolve(args: argparse.Namespace) -> tuple[TrainConfig, Path, dict[str, Any]]:
    """The config, the run folder and the run's record (new or resumed)."""
    if args.resume:
        run = Path(args.resume)
        if not (run / "config.yaml").is_file():
            raise ConfigError(f"--resume: {str(run)!r} is not a run folder (no config.yaml)")
        rec = yaml.safe_load((run / "config.yaml").read_text())
        cfg = load_config(run / "config.yaml", rec["algo"], rec["env_id"],
                          {"n_timesteps": args.total_timesteps} if args.total_timesteps else None)
        return cfg, run, rec
    config = args.config or str(Path("configs") / f"{args.algo}.yaml")
    over: dict[str, Any] = {}
    if args.total_timesteps:
        over["n_timesteps"] = args.total_timesteps
    if args.n_envs:
        over["n_envs"] = args.n_envs
    cfg = load_config(config, args.algo, args.env, over)
    if args.task:
        registered = task_of(cfg.env_id, {}).name
        cfg.env_kwargs["task"] = args.task
        if args.task != registered:
            cfg.env_kwargs.setdefault("task_kwargs", {})
    task = task_of(cfg.env_id, cfg.env_kwargs)  # validates the task and its kwargs
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run = Path(args.run_dir or Path("runs") / f"{args.algo}_{args.env}_{task.name}_s{args.seed}_{stamp}")
    if (run / "model.zip").exists():
        raise ConfigError(f"run folder {str(run)!r} already holds a model; use --resume {run}")
    rec = {"algo": cfg.algo, "env_id": cfg.env_id, "task": task.name, "seed": args.seed,
           "config_file": config}
    if args.curriculum:
        if not Path(args.curriculum).is_file():
            raise ConfigError(f"--curriculum: no start-state pool {args.curriculum!r}; make one with "
                              f"python -m agents.curriculum --out {args.curriculum}")
        if args.curriculum_depth < 0 or not 0 <= args.curriculum_default <= 1:
            raise ConfigError("--curriculum-depth must be >= 0 and --curriculum-default in [0, 1]")
        rec["curriculum"] = {"pool": str(args.curriculum), "max_depth": args.curriculum_depth,
                             "p_default": args.curriculum_default}
    return cfg, run, rec


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        cfg, run, rec = resolve(args)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    import torch
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback

    from .callbacks import ChaosMetricsCallback, SaveNormalizerCallback

    torch.set_num_threads(args.torch_threads)
    run.mkdir(parents=True, exist_ok=True)
    seed = int(rec["seed"])
    cls = algo_class(cfg.algo)
    resuming = bool(args.resume)
    cmd = "python -m agents.train " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    with open(run / "command.txt", "a") as f:
        f.write(cmd + "\n")
    (run / "config.yaml").write_text(yaml.safe_dump({**rec, **cfg.to_block()}, sort_keys=False))
    meta_path = run / "meta.json"
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {"segments": []}
    import gymnasium
    import stable_baselines3

    meta.update({"package_version": lce_jump_env.__version__, "git_commit": git_commit(),
                 "python": platform.python_version(), "stable_baselines3": stable_baselines3.__version__,
                 "torch": torch.__version__, "gymnasium": gymnasium.__version__,
                 "algo": cfg.algo, "env_id": cfg.env_id, "task": rec["task"], "seed": seed})

    venv, eval_env, recorder = make_envs(cfg, seed, args.n_eval_envs, run)
    extra_callbacks = []
    if rec.get("curriculum"):
        from lce_jump_env.vector import _sb3_class

        from .callbacks import find_wrapper
        from .curriculum import StartSampler, make_callback

        cur = rec["curriculum"]
        sampler = StartSampler.load(cur["pool"], max_depth=int(cur["max_depth"]),
                                    p_default=float(cur["p_default"]), seed=seed)
        find_wrapper(venv, _sb3_class()).reset_options_fn = sampler
        extra_callbacks.append(make_callback(sampler, cfg.n_timesteps))
    if resuming:
        if not (run / "model.zip").is_file():
            print(f"error: --resume: no model.zip in {run}", file=sys.stderr)
            return 2
        model = cls.load(str(run / "model.zip"), env=venv, device="cpu",
                         tensorboard_log=str(run / "tb"))
        if (run / "replay_buffer.pkl").is_file() and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(str(run / "replay_buffer.pkl"))
    else:
        model = cls(cfg.policy, venv, seed=seed, device="cpu", tensorboard_log=str(run / "tb"),
                    verbose=args.verbose, **cfg.model_kwargs())
    start_steps = int(model.num_timesteps)
    remaining = cfg.n_timesteps - start_steps
    if remaining <= 0:
        print(f"{run}: already trained for {start_steps} >= {cfg.n_timesteps} steps; "
              f"pass a larger --total-timesteps to continue")
        return 0
    n = cfg.n_envs
    period, tol, window = recorder.period, recorder.tol, recorder.window
    chaos = ChaosMetricsCallback(recorder, log_path=str(run / "eval" / "chaos_metrics.jsonl"))
    callbacks = [
        EvalCallback(eval_env, n_eval_episodes=args.eval_episodes,
                     eval_freq=max(args.eval_freq // n, 1), log_path=str(run / "eval"),
                     best_model_save_path=str(run / "best"), deterministic=True,
                     callback_after_eval=chaos,
                     callback_on_new_best=SaveNormalizerCallback(str(run / "best")), verbose=0),
        CheckpointCallback(save_freq=max(args.checkpoint_freq // n, 1),
                           save_path=str(run / "checkpoints"), name_prefix="model",
                           save_vecnormalize=cfg.normalize is not None),
    ] + extra_callbacks
    print(f"run folder: {run}\n{cfg.algo.upper()} on {cfg.env_id} (task {rec['task']}, period {period}, "
          f"tol {tol}), {n} envs, steps {start_steps} -> {cfg.n_timesteps}, seed {seed}")
    t0 = time.time()
    status = "completed"
    try:
        model.learn(remaining, callback=callbacks, progress_bar=not args.no_progress_bar,
                    reset_num_timesteps=not resuming, tb_log_name="run")
    except KeyboardInterrupt:
        status = "interrupted"
        print(f"\ninterrupted at {model.num_timesteps} steps; saving. Continue with:\n"
              f"  python -m agents.train --resume {run}")
    wall = time.time() - t0
    save_run(model, run)
    meta["segments"].append({"from_steps": start_steps, "to_steps": int(model.num_timesteps),
                             "wall_seconds": round(wall, 1), "status": status,
                             "finished": time.strftime("%Y-%m-%dT%H:%M:%S")})
    meta["num_timesteps"] = int(model.num_timesteps)
    # a run distilled by agents.imitate first also counts the time of its DAgger rounds
    meta["wall_seconds_total"] = round(sum(s["wall_seconds"] for s in meta["segments"])
                                       + meta.get("dagger", {}).get("wall_seconds", 0.0), 1)
    meta["status"] = status
    if chaos.last:
        meta["last_eval"] = chaos.last
    meta_path.write_text(json.dumps(meta, indent=2))
    print(f"{status}: {model.num_timesteps} steps in {wall:.0f} s; saved to {run}")
    if args.export and status == "completed":
        print(f"exported to {export(run, Path(args.export))}")
    return 130 if status == "interrupted" else 0


if __name__ == "__main__":
    sys.exit(main())
