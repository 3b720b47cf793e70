"""Train SB3 PPO or SAC on the batched balloon env.

The training runner of ``python -m agents.train`` (:func:`run_training`, also what
``agents.tune`` runs for each trial). The command, its env and callbacks, and the run folder it
writes are described in :mod:`agents.train`, the script users run.
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from .config import ALGOS, ConfigError, TrainConfig, algo_class, dump_yaml, load_config, read_yaml
from .provenance import provenance
from lce_jump_env.control.tasks import task_of, task_targets
from .metrics import strict_json
from lce_jump_env.control.normalizer import NPZ_NAME, PKL_NAME, NormalizerError, load_vecnormalize, save_vecnormalize
from .runlock import RunLock, RunLockedError

#: first seed of the evaluation episodes (training envs use ``seed .. seed + n_envs - 1``)
EVAL_SEED = 10_000


def make_envs(cfg: TrainConfig, seed: int, n_eval_envs: int, run: Path, resuming: bool = False,
              trust_pickle: bool = False):
    """``(train_env, eval_env, recorder)``: the batched training env and the evaluation env.

    ``resuming``: append to the run's ``monitor.csv`` and restore the normaliser from its
    ``vecnormalize.npz`` (from ``vecnormalize.pkl`` only with ``trust_pickle``).
    """
    from stable_baselines3.common.monitor import ResultsWriter
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from lce_jump_env.envs.vector import make_sb3_vec_env

    from .callbacks import ChaosRecorder

    task = task_of(cfg.env_id, cfg.env_kwargs)
    keys = ("episode_mean_apex_height", "episode_period") + (("is_success",) if task.has_success else ())
    from lce_jump_env.control.features import wrap_vec_env

    venv = make_sb3_vec_env(cfg.env_id, n_envs=cfg.n_envs, **cfg.env_kwargs)
    venv.seed(seed)
    monitor = run / "monitor.csv"
    append = resuming and monitor.is_file() and monitor.stat().st_size > 0
    venv = VecMonitor(wrap_vec_env(venv, cfg.vec_env_wrapper), None if append else str(monitor),
                      info_keywords=keys)
    if append:  # keep the episodes of the earlier segments (VecMonitor itself would truncate)
        venv.results_writer = ResultsWriter(str(monitor), extra_keys=keys, override_existing=False)
    eval_venv = wrap_vec_env(make_sb3_vec_env(cfg.env_id, n_envs=n_eval_envs, info_keys="all",
                                              **cfg.env_kwargs), cfg.vec_env_wrapper)
    period, tol, window = task_targets(task)
    recorder = ChaosRecorder(VecMonitor(eval_venv), seed=EVAL_SEED, period=period, tol=tol,
                             window=window)
    eval_env = recorder
    if cfg.normalize is not None:
        kw = dict(cfg.normalize)
        kw.setdefault("gamma", cfg.algo_kwargs.get("gamma", 0.99))
        npz, pkl = run / NPZ_NAME, run / PKL_NAME
        if resuming and npz.is_file():
            try:
                venv = load_vecnormalize(npz, venv, training=True)
            except NormalizerError as e:
                raise ConfigError(f"--resume: {e}") from None
        elif resuming and pkl.is_file():
            if not trust_pickle:
                raise ConfigError(
                    f"--resume: {run} has its normaliser only as {PKL_NAME}, a pickle, and loading "
                    f"a pickle runs any code it holds. If you made this run yourself, pass "
                    f"--trust-pickle (the next save writes {NPZ_NAME}, which needs no trust); "
                    f"otherwise do not resume it")
            from lce_jump_env.control.normalizer import load_vecnormalize_pickle

            venv = load_vecnormalize_pickle(pkl, venv)
            venv.training = True
        else:
            venv = VecNormalize(venv, **kw)
        eval_env = VecNormalize(recorder, training=False, norm_obs=kw.get("norm_obs", True),
                                norm_reward=False, clip_obs=kw.get("clip_obs", 10.0))
    return venv, eval_env, recorder


def save_run(model, run: Path) -> None:
    """Save the model, its normaliser (``vecnormalize.npz``) and (SAC) its replay buffer into
    ``run``."""
    from stable_baselines3.common.vec_env import VecNormalize

    from .callbacks import find_wrapper

    model.save(str(run / "model.zip"))
    vn = find_wrapper(model.get_env(), VecNormalize)
    if vn is not None:
        save_vecnormalize(vn, run / NPZ_NAME)
    if hasattr(model, "save_replay_buffer"):
        model.save_replay_buffer(str(run / "replay_buffer.pkl"))


def export(run: Path, dest: Path) -> Path:
    """Copy the best (else the final) model of ``run`` with its normaliser and records to ``dest``."""
    dest.mkdir(parents=True, exist_ok=True)
    best = run / "best" / "best_model.zip"
    src_model, src_vn = (best, run / "best" / NPZ_NAME) if best.is_file() \
        else (run / "model.zip", run / NPZ_NAME)
    algo = read_yaml(run / "config.yaml")["algo"]
    model = algo_class(algo).load(str(src_model), device="cpu")
    model.tensorboard_log = None  # no machine paths in a shared model file
    model.save(str(dest / "model.zip"))
    if src_vn.is_file():
        shutil.copy(src_vn, dest / NPZ_NAME)
    elif src_vn.with_suffix(".pkl").is_file():
        print(f"warning: {src_vn.with_suffix('.pkl')} is a pickle and is not exported; resume the "
              f"run once (--trust-pickle) to write {NPZ_NAME}", file=sys.stderr)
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
    ap.add_argument("--trust-pickle", action="store_true",
                    help="--resume: load the run's vecnormalize.pkl if it has no vecnormalize.npz "
                         "(unpickling runs code: only for runs you made yourself)")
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
        rec = read_yaml(run / "config.yaml")
        if not isinstance(rec, dict) or not isinstance(rec.get("algo"), str) \
                or not isinstance(rec.get("env_id"), str):
            raise ConfigError(f"--resume: {run / 'config.yaml'} does not name the run's algo and "
                              f"env_id; it was not written by agents.train")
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


def run_training(argv: list[str] | None = None) -> int:
    """The training of ``python -m agents.train ARGS`` (``argv``: ARGS), its exit code."""
    args = parse_args(argv)
    try:
        cfg, run, rec = resolve(args)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    created = not run.exists()
    try:
        run.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        print(f"error: cannot make the run folder {str(run)!r}: {e}; choose another --run-dir",
              file=sys.stderr)
        return 2
    lock = RunLock(run)
    try:
        lock.acquire()
    except (RunLockedError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        return _train(args, argv, cfg, run, rec, created)
    finally:
        lock.release()


class _SetupError(Exception):
    """A run that failed before its first step (the message is for the user)."""


def _build(args: argparse.Namespace, cfg: TrainConfig, run: Path, rec: dict[str, Any], cls: type,
           seed: int, resuming: bool):
    """``(model, venv, eval_env, recorder, extra_callbacks)``, or :class:`_SetupError`."""
    try:
        venv, eval_env, recorder = make_envs(cfg, seed, args.n_eval_envs, run, resuming,
                                             args.trust_pickle)
    except ConfigError as e:
        raise _SetupError(str(e)) from None
    extra_callbacks = []
    if rec.get("curriculum"):
        from lce_jump_env.envs.vector import SB3VecEnv

        from .callbacks import find_wrapper
        from .starts import StartSampler, make_callback

        cur = rec["curriculum"]
        sampler = StartSampler.load(cur["pool"], max_depth=int(cur["max_depth"]),
                                    p_default=float(cur["p_default"]), seed=seed)
        find_wrapper(venv, SB3VecEnv).reset_options_fn = sampler
        extra_callbacks.append(make_callback(sampler, cfg.n_timesteps))
    if resuming:
        if not (run / "model.zip").is_file():
            raise _SetupError(f"--resume: no model.zip in {run}")
        buffer = run / "replay_buffer.pkl"
        if buffer.is_file() and not args.trust_pickle and cls.__name__ == "SAC":
            raise _SetupError(
                f"--resume: {buffer} is a pickle, and loading a pickle runs any code it holds. If "
                f"you made this run yourself, pass --trust-pickle; to continue with an empty "
                f"replay buffer instead, move the file away")
        model = cls.load(str(run / "model.zip"), env=venv, device="cpu",
                         tensorboard_log=str(run / "tb"))
        if buffer.is_file() and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(str(buffer))
    else:
        try:
            model = cls(cfg.policy, venv, seed=seed, device="cpu", tensorboard_log=str(run / "tb"),
                        verbose=args.verbose, **cfg.model_kwargs())
        except (ValueError, TypeError, AssertionError, KeyError) as e:
            # SB3 checks some keywords only in the constructor (an assert for n_steps, ...)
            raise _SetupError(f"the config {rec.get('config_file', 'config.yaml')!r} does not make a "
                              f"{cls.__name__}: {type(e).__name__}: {e}") from None
    return model, venv, eval_env, recorder, extra_callbacks


def _train(args: argparse.Namespace, argv: list[str] | None, cfg: TrainConfig, run: Path,
           rec: dict[str, Any], created: bool) -> int:
    """Train into the locked folder ``run`` (``created``: this process made it)."""
    import torch
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback

    from .callbacks import ChaosMetricsCallback, SaveNormalizerCallback

    torch.set_num_threads(args.torch_threads)
    seed = int(rec["seed"])
    cls = algo_class(cfg.algo)
    resuming = bool(args.resume)
    try:
        model, venv, eval_env, recorder, extra_callbacks = _build(args, cfg, run, rec, cls, seed,
                                                                  resuming)
    except _SetupError as e:
        print(f"error: {e}", file=sys.stderr)
        if created:  # leave no half-made run folder behind
            shutil.rmtree(run, ignore_errors=True)
        return 2
    # the records are written once the run is known to start
    cmd = "python -m agents.train " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    with open(run / "command.txt", "a") as f:
        f.write(cmd + "\n")
    (run / "config.yaml").write_text(dump_yaml({**rec, **cfg.to_block()}, sort_keys=False))
    meta_path = run / "meta.json"
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {"segments": []}
    import gymnasium
    import stable_baselines3

    meta.update({**provenance(stable_baselines3=stable_baselines3.__version__,
                              torch=torch.__version__, gymnasium=gymnasium.__version__),
                 "algo": cfg.algo, "env_id": cfg.env_id, "task": rec["task"], "seed": seed})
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
    # a run distilled by agents.imitate or agents.distill first also counts the time of its
    # DAgger rounds
    meta["wall_seconds_total"] = round(sum(s["wall_seconds"] for s in meta["segments"])
                                       + meta.get("dagger", {}).get("wall_seconds", 0.0)
                                       + meta.get("distill", {}).get("wall_seconds", 0.0), 1)
    meta["status"] = status
    if chaos.last:
        meta["last_eval"] = chaos.last
    meta_path.write_text(strict_json(meta, indent=2))
    print(f"{status}: {model.num_timesteps} steps in {wall:.0f} s; saved to {run}")
    if args.export and status == "completed":
        print(f"exported to {export(run, Path(args.export))}")
    return 130 if status == "interrupted" else 0

