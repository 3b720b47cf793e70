"""Train SB3 PPO or SAC on the batched balloon env.

The training runner of ``python -m agents.train`` (:func:`run_training`, also what
``agents.tune`` runs for each trial). The command, its env and callbacks, and the run folder it
writes are described in :mod:`agents.train`, the script users run.
"""

from __future__ import annotations

import argparse
import inspect
import json
import shlex
import shutil
import sys
import time
import warnings
import zipfile
from pathlib import Path
from typing import Any

from lce_jump_env.control.normalizer import NPZ_NAME, PKL_NAME, NormalizerError, load_vecnormalize
from lce_jump_env.control.tasks import task_of, task_targets

from .config import (
    ALGOS,
    ConfigError,
    ConfigWarning,
    TrainConfig,
    algo_class,
    dump_yaml,
    load_config,
    read_yaml,
)
from .metrics import strict_json
from .provenance import atomic_write, provenance, remove_partial_files
from .runlock import RunLock, RunLockedError

#: first seed of the evaluation episodes (training envs use ``seed .. seed + n_envs - 1``)
EVAL_SEED = 10_000


#: what a folder holds once a training has started in it (a fresh run refuses such a folder)
RUN_FILES = ("config.yaml", "command.txt", "meta.json", "model.zip", NPZ_NAME, PKL_NAME,
             "replay_buffer.pkl", "monitor.csv", "best", "checkpoints", "eval", "tb")


def make_envs(cfg: TrainConfig, seed: int, n_eval_envs: int, run: Path, resuming: bool = False,
              trust_pickle: bool = False, npz: Path | None = None):
    """``(train_env, eval_env, recorder)``: the batched training env and the evaluation env.

    ``resuming``: append to the run's ``monitor.csv`` and restore the normaliser from ``npz``
    (default: the run's ``vecnormalize.npz``; its ``vecnormalize.pkl`` only with
    ``trust_pickle``).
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
        npz, pkl = npz or run / NPZ_NAME, run / PKL_NAME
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
    ``run``, each file replaced whole (:func:`save_together`): a kill while saving leaves the
    previous ones."""
    from .callbacks import save_together

    save_together(model, run / "model.zip", run / NPZ_NAME,
                  run / "replay_buffer.pkl" if hasattr(model, "save_replay_buffer") else None)


#: pickled fields of an SB3 model file that are rebuilt here instead: ``None`` is what SB3's
#: ``_setup_model``/``learn`` remake themselves (the schedules from ``learning_rate`` and
#: ``clip_range``, the buffers, the last observation, which a resumed run resets anyway); the
#: episode-statistics windows start empty (they feed only the ``rollout/ep_*`` logs)
REBUILT = {"lr_schedule": None, "_last_obs": None, "_last_episode_starts": None,
           "_last_original_obs": None, "ep_info_buffer": None, "ep_success_buffer": None,
           "rollout_buffer_class": None, "replay_buffer_class": None, "ent_coef_tensor": None,
           "batch_norm_stats": None, "batch_norm_stats_target": None}


def load_model(cls: type, path: Path, cfg: TrainConfig, env: Any, trust_pickle: bool = False,
               **kwargs: Any):
    """The SB3 model in ``path`` (a run's own file), loaded without unpickling anything.

    SB3 keeps the fields of a model that JSON cannot hold (the policy class, the spaces, the
    schedules, ...) as pickles in the file's ``data``, and ``cls.load`` unpickles them: a crafted
    file runs its code then. Here each of them is rebuilt from the run's config ``cfg`` and
    ``env`` and handed to SB3 as ``custom_objects``, which replaces a field without reading it;
    a file with a pickled field that cannot be rebuilt is refused (:class:`ConfigError`) unless
    ``trust_pickle``, which loads it as SB3 does. ``kwargs`` go to ``cls.load``.
    """
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
    except Exception as e:  # noqa: BLE001 - BadZipFile, KeyError, JSON errors: all "not a model"
        raise ConfigError(f"{path}: not a readable SB3 model file ({type(e).__name__}: {e})") from None
    if trust_pickle:
        return _sb3_load(cls, path, env, **kwargs)
    pickled = [k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v]
    sig = inspect.signature(cls.__init__).parameters
    known: dict[str, Any] = {k: p.default for k, p in sig.items()
                             if p.default is not inspect.Parameter.empty}
    known.update(cfg.model_kwargs())
    known.update(REBUILT)
    known["observation_space"] = env.observation_space
    known["action_space"] = env.action_space
    if cfg.policy in getattr(cls, "policy_aliases", {}):
        known["policy_class"] = cls.policy_aliases[cfg.policy]
    unknown = [k for k in pickled if k not in known]
    if unknown:
        raise ConfigError(
            f"{path}: the field(s) {unknown} of this model file are pickled, and loading a pickle "
            f"runs any code it holds; they are not fields a {cls.__name__} run of this config "
            f"has. If you made this file yourself, pass --trust-pickle; otherwise do not use it")
    for name in ("observation_space", "action_space"):
        saved = data.get(name, {})
        shape = saved.get("_shape") if isinstance(saved, dict) else None
        if shape is not None and tuple(shape) != tuple(known[name].shape):
            raise ConfigError(f"{path}: the model was trained with an {name} of shape "
                              f"{tuple(shape)}, but the run's env has {tuple(known[name].shape)}: "
                              f"it is not this run's model")
    return _sb3_load(cls, path, env, custom_objects={k: known[k] for k in pickled}, **kwargs)


def _sb3_load(cls: type, path: Path, env: Any, **kwargs: Any):
    """``cls.load(path, env)``, its failures on a model of another shape as a
    :class:`ConfigError`."""
    try:
        return cls.load(str(path), env=env, device="cpu", **kwargs)
    except (RuntimeError, ValueError, KeyError, AssertionError) as e:
        raise ConfigError(f"{path}: does not load into a {cls.__name__} of the run's config and "
                          f"env ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
                          f"it is not this run's model") from None


def _spaces_env(cfg: TrainConfig) -> Any:
    """A one-env vector env of ``cfg`` (what a model is loaded against when no training env is
    at hand)."""
    from lce_jump_env.control.features import wrap_vec_env
    from lce_jump_env.envs.vector import make_sb3_vec_env

    return wrap_vec_env(make_sb3_vec_env(cfg.env_id, n_envs=1, **cfg.env_kwargs),
                        cfg.vec_env_wrapper)


def _copy_strict_json(src: Path, dest: Path) -> None:
    """Copy the JSON (``.json``) or JSON-lines file ``src`` to ``dest`` as strict JSON (``null``
    for a NaN that an older writer left bare)."""
    text = src.read_text()
    if src.suffix == ".jsonl":
        out = "".join(strict_json(json.loads(line)) + "\n" for line in text.splitlines()
                      if line.strip())
    else:
        out = strict_json(json.loads(text), indent=2)
    with atomic_write(dest, "w") as f:
        f.write(out)


def _copy(src: Path, dest: Path) -> None:
    with atomic_write(dest) as f:
        f.write(src.read_bytes())


#: the files an export writes (what of them an export does not write is removed from ``dest``)
EXPORT_FILES = ("model.zip", NPZ_NAME, "config.yaml", "command.txt", "meta.json", "source.txt",
                "evaluations.npz", "chaos_metrics.jsonl")


def export(run: Path, dest: Path, trust_pickle: bool = False) -> Path:
    """Copy the best (else the final) model of ``run`` with its normaliser and records to
    ``dest``; the model is loaded and saved again (:func:`load_model`, nothing unpickled), and
    the JSON records are written as strict JSON. Files of :data:`EXPORT_FILES` that an earlier
    export left in ``dest`` and this one does not write are removed (with a note), so that a
    folder never mixes two runs; other files (a model card, plots) stay."""
    dest.mkdir(parents=True, exist_ok=True)
    best = run / "best" / "best_model.zip"
    src_model, src_vn = (best, run / "best" / NPZ_NAME) if best.is_file() \
        else (run / "model.zip", run / NPZ_NAME)
    rec = read_yaml(run / "config.yaml")
    cfg = load_config(run / "config.yaml", rec["algo"], rec["env_id"])
    model = load_model(algo_class(cfg.algo), src_model, cfg, _spaces_env(cfg),
                       trust_pickle=trust_pickle)
    model.tensorboard_log = None  # no machine paths in a shared model file
    with atomic_write(dest / "model.zip") as f:
        model.save(f)
    written = {"model.zip", "meta.json", "source.txt"}
    if src_vn.is_file():
        _copy(src_vn, dest / NPZ_NAME)
        written.add(NPZ_NAME)
    elif src_vn.with_suffix(".pkl").is_file():
        print(f"warning: {src_vn.with_suffix('.pkl')} is a pickle and is not exported; resume the "
              f"run once (--trust-pickle) to write {NPZ_NAME}", file=sys.stderr)
    for name in ("config.yaml", "command.txt"):
        _copy(run / name, dest / name)
        written.add(name)
    _copy_strict_json(run / "meta.json", dest / "meta.json")
    with atomic_write(dest / "source.txt", "w") as f:
        f.write(f"{src_model.relative_to(run)} of the run\n")
    if (run / "eval" / "evaluations.npz").is_file():
        _copy(run / "eval" / "evaluations.npz", dest / "evaluations.npz")
        written.add("evaluations.npz")
    if (run / "eval" / "chaos_metrics.jsonl").is_file():
        _copy_strict_json(run / "eval" / "chaos_metrics.jsonl", dest / "chaos_metrics.jsonl")
        written.add("chaos_metrics.jsonl")
    for name in EXPORT_FILES:
        if name not in written and (dest / name).is_file():
            (dest / name).unlink()
            print(f"note: removed {dest / name}, left by an earlier export (not of this run)",
                  file=sys.stderr)
    return dest


def run_files(run: Path) -> list[str]:
    """What of a training's files and folders (:data:`RUN_FILES`) the folder ``run`` holds."""
    return [n for n in RUN_FILES if (run / n).exists()]


def _refuse_used(run: Path) -> None:
    """A :class:`ConfigError` when a fresh run would go into the folder of another run."""
    used = run_files(run)
    if used:
        raise ConfigError(f"run folder {str(run)!r} holds another run ({', '.join(used)}); "
                          f"continue it with --resume {run}, or choose another --run-dir (a new "
                          f"run never mixes its files with an earlier one's)")


def resume_source(run: Path, normalized: bool) -> tuple[Path, Path | None, int]:
    """``(model, normaliser, steps)`` a resumed run starts from: ``model.zip`` with its
    ``vecnormalize.npz``, or the newest complete checkpoint when it is newer (a run killed
    before its first end-of-segment save has none, or an older one); a
    :class:`ConfigError` when there is neither."""
    from .callbacks import checkpoints, zip_steps

    main = run / "model.zip"
    steps = zip_steps(main) if main.is_file() else None
    ckpts = checkpoints(run / "checkpoints", normalized)
    if ckpts and (steps is None or ckpts[0][0] > steps):
        return ckpts[0][1], ckpts[0][2], ckpts[0][0]
    if steps is None:
        what = "no model.zip" if not main.is_file() else "a damaged model.zip"
        raise ConfigError(f"--resume: {run} has {what} and no complete checkpoint "
                          f"(checkpoints/model_<steps>_steps.zip" +
                          (" with its model_vecnormalize_<steps>_steps.npz" if normalized else "")
                          + "); nothing to continue from: start a new run in another folder")
    return main, run / NPZ_NAME, steps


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
                    help="--resume, --export: load the run's vecnormalize.pkl if it has no "
                         "vecnormalize.npz, and model files with pickled fields the config "
                         "cannot rebuild (unpickling runs code: only for runs you made yourself)")
    ap.add_argument("--curriculum", metavar="POOL",
                    help="start-state pool (python -m agents.curriculum): reverse curriculum")
    ap.add_argument("--curriculum-depth", type=int, default=60,
                    help="curriculum: largest number of beats before capture a start may lie")
    ap.add_argument("--curriculum-default", type=float, default=0.2,
                    help="curriculum: fraction of episodes from the task's own start")
    ap.add_argument("--init-from", metavar="MODEL_DIR",
                    help="start a new run from the policy weights of a trained model folder "
                         "(its model.zip, read without unpickling) of the same algorithm and "
                         "spaces: a curriculum over env options, e.g. hold -> capture")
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
    _refuse_used(run)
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
    if args.init_from:
        if not (Path(args.init_from) / "model.zip").is_file():
            raise ConfigError(f"--init-from: {args.init_from!r} has no model.zip (a folder "
                              f"of agents.train or its --export)")
        if cfg.normalize is not None:
            raise ConfigError("--init-from starts from the weights alone: a config that "
                              "normalises the observations (normalize) would show them other "
                              "statistics than they were trained on; use normalize: false")
        rec["init_from"] = str(args.init_from)
    return cfg, run, rec


def init_weights(model: Any, folder: Path) -> None:
    """Load the policy weights of the model folder ``folder`` (its ``model.zip``'s
    ``policy.pth``, read as tensors only) into ``model``; a :class:`ConfigError` names a
    mismatch (another algorithm, architecture or spaces)."""
    from lce_jump_env.control.folder import (
        MAX_ARCHIVE_BYTES,
        load_weights,
        open_zip,
        state_tensors,
    )

    zp = folder / "model.zip"
    with open_zip(zp, str(zp), MAX_ARCHIVE_BYTES, "SB3 model") as z:
        try:
            raw = z.read("policy.pth")
        except KeyError:
            raise ConfigError(f"--init-from: {zp} is not an SB3 model (no policy.pth)") from None
    state = load_weights(raw, f"{zp}:policy.pth", MAX_ARCHIVE_BYTES)
    own = model.policy.state_dict()
    bad = sorted(k for k in set(own) | set(state)
                 if k not in own or k not in state or own[k].shape != state[k].shape)
    if bad:
        raise ConfigError(f"--init-from: {zp} does not fit this run's policy (another "
                          f"algorithm, architecture or spaces): {bad[:4]}")
    model.policy.load_state_dict(state_tensors(state))


def run_training(argv: list[str] | None = None) -> int:
    """The training of ``python -m agents.train ARGS`` (``argv``: ARGS), its exit code."""
    args = parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ConfigWarning)
            cfg, run, rec = resolve(args)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for w in caught:
        if issubclass(w.category, ConfigWarning):
            print(f"warning: {w.message}", file=sys.stderr)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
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
        if not args.resume:
            try:  # again under the lock: another run may have started here meanwhile
                _refuse_used(run)
            except ConfigError as e:
                print(f"error: {e}", file=sys.stderr)
                return 2
        for p in remove_partial_files(run):
            print(f"note: removed {p.relative_to(run)}, a file a killed save left unfinished",
                  file=sys.stderr)
        return _train(args, argv, cfg, run, rec, created)
    finally:
        lock.release()


class _SetupError(Exception):
    """A run that failed before its first step (the message is for the user)."""


def _build(args: argparse.Namespace, cfg: TrainConfig, run: Path, rec: dict[str, Any], cls: type,
           seed: int, resuming: bool):
    """``(model, venv, eval_env, recorder, extra_callbacks, source)`` (``source``: the file
    a resumed run starts from, None for a new run), or :class:`_SetupError`."""
    src, src_npz = run / "model.zip", None
    if resuming:
        try:
            src, src_npz, steps = resume_source(run, cfg.normalize is not None)
        except ConfigError as e:
            raise _SetupError(str(e)) from None
        if src != run / "model.zip":
            print(f"note: resuming from the newest complete checkpoint, {src.relative_to(run)} "
                  f"({steps} steps)", file=sys.stderr)
    try:
        venv, eval_env, recorder = make_envs(cfg, seed, args.n_eval_envs, run, resuming,
                                             args.trust_pickle, src_npz)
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
        buffer = run / "replay_buffer.pkl"
        if src != run / "model.zip":
            buffer = None  # the run's buffer belongs to its older model.zip
        elif buffer.is_file() and not args.trust_pickle and cls.__name__ == "SAC":
            raise _SetupError(
                f"--resume: {buffer} is a pickle, and loading a pickle runs any code it holds. If "
                f"you made this run yourself, pass --trust-pickle; to continue with an empty "
                f"replay buffer instead, move the file away")
        try:
            model = load_model(cls, src, cfg, venv, args.trust_pickle,
                               tensorboard_log=str(run / "tb"))
        except ConfigError as e:
            raise _SetupError(f"--resume: {e}") from None
        if buffer is not None and buffer.is_file() and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(str(buffer))
    else:
        try:
            model = cls(cfg.policy, venv, seed=seed, device="cpu", tensorboard_log=str(run / "tb"),
                        verbose=args.verbose, **cfg.model_kwargs())
        except (ValueError, TypeError, AssertionError, KeyError) as e:
            # SB3 checks some keywords only in the constructor (an assert for n_steps, ...)
            raise _SetupError(f"the config {rec.get('config_file', 'config.yaml')!r} does not make a "
                              f"{cls.__name__}: {type(e).__name__}: {e}") from None
        if rec.get("init_from"):
            try:
                init_weights(model, Path(rec["init_from"]))
            except ConfigError as e:
                raise _SetupError(str(e)) from None
    return model, venv, eval_env, recorder, extra_callbacks, src if resuming else None


def _train(args: argparse.Namespace, argv: list[str] | None, cfg: TrainConfig, run: Path,
           rec: dict[str, Any], created: bool) -> int:
    """Train into the locked folder ``run`` (``created``: this process made it)."""
    import torch

    from .callbacks import (
        ChaosMetricsCallback,
        RunCheckpointCallback,
        RunEvalCallback,
        SaveBestCallback,
    )

    torch.set_num_threads(args.torch_threads)
    seed = int(rec["seed"])
    cls = algo_class(cfg.algo)
    resuming = bool(args.resume)
    try:
        model, venv, eval_env, recorder, extra_callbacks, source = _build(args, cfg, run, rec, cls,
                                                                          seed, resuming)
    except _SetupError as e:
        print(f"error: {e}", file=sys.stderr)
        if created:  # leave no half-made run folder behind
            shutil.rmtree(run, ignore_errors=True)
        return 2
    # the records are written once the run is known to start
    cmd = "python -m agents.train " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    old_cmds = (run / "command.txt").read_text() if (run / "command.txt").is_file() else ""
    with atomic_write(run / "command.txt", "w") as f:
        f.write(old_cmds + cmd + "\n")
    with atomic_write(run / "config.yaml", "w") as f:
        f.write(dump_yaml({**rec, **cfg.to_block()}, sort_keys=False))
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
        RunEvalCallback(eval_env, n_eval_episodes=args.eval_episodes,
                        eval_freq=max(args.eval_freq // n, 1), log_path=str(run / "eval"),
                        best_model_save_path=None, deterministic=True, callback_after_eval=chaos,
                        callback_on_new_best=SaveBestCallback(run / "best"), verbose=0,
                        resume=resuming),
        RunCheckpointCallback(max(args.checkpoint_freq // n, 1), run / "checkpoints",
                              save_normalizer=cfg.normalize is not None),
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
    segment = {"from_steps": start_steps, "to_steps": int(model.num_timesteps),
               "wall_seconds": round(wall, 1), "status": status,
               "finished": time.strftime("%Y-%m-%dT%H:%M:%S")}
    if source is not None and source != run / "model.zip":
        segment["resumed_from"] = source.relative_to(run).as_posix()
    meta["segments"].append(segment)
    meta["num_timesteps"] = int(model.num_timesteps)
    # a run distilled by agents.imitate or agents.distill first also counts the time of its
    # DAgger rounds
    meta["wall_seconds_total"] = round(sum(s["wall_seconds"] for s in meta["segments"])
                                       + meta.get("dagger", {}).get("wall_seconds", 0.0)
                                       + meta.get("distill", {}).get("wall_seconds", 0.0), 1)
    meta["status"] = status
    if chaos.last:
        meta["last_eval"] = chaos.last
    with atomic_write(meta_path, "w") as f:
        f.write(strict_json(meta, indent=2))
    print(f"{status}: {model.num_timesteps} steps in {wall:.0f} s; saved to {run}")
    if args.export and status == "completed":
        try:
            print(f"exported to {export(run, Path(args.export), args.trust_pickle)}")
        except ConfigError as e:
            print(f"error: --export: {e}", file=sys.stderr)
            return 2
    return 130 if status == "interrupted" else 0

