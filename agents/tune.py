"""Training at scale on Ray: a hyperparameter search with Ray Tune, and one config over many seeds.

    python -m agents.tune search --algo ppo --env LCEBalloonJump-v0 [--task ...]
        [--config configs/ppo.yaml] [--trials 32] [--timesteps 100000] [--out runs/tune_<name>]
        [--yaml configs/<algo>_tuned_<task>.yaml] [--resume] [--ray ADDRESS]
    python -m agents.tune seeds --algo ppo --env LCEBalloonJump-v0 --seeds 0..7
        [--config configs/ppo.yaml] [--timesteps N] [--out runs/seeds_<name>] [--ray ADDRESS]

``search``: Ray Tune with Optuna as the search algorithm (TPE, seeded) over the algorithm's
search space (:data:`SPACES`), each trial an ``agents.train`` run with its own run folder
``<out>/runs/<trial id>`` and its own config file beside it (the block of ``--config`` with the
trial's hyperparameters). A trial's score is the mean evaluation return of its last
evaluation (``eval/evaluations.npz``). At the end the best trial's hyperparameters are written
as an RL Zoo block (``--yaml``, read back by :func:`agents.lib.config.load_config` before it is
written), ``n_timesteps`` and every key not searched kept from ``--config``. ``--resume``
continues an interrupted search from ``<out>/tune``: finished trials are kept, unfinished and
errored ones run again, and a trial whose run folder holds an interrupted training continues
it (``agents.train --resume``).

``seeds``: one ``agents.train`` run per seed (``0..N`` inclusive, or ``0,3,5``), each a Ray task
on one CPU (here, one after another, without ``--ray``), run folders ``<out>/s<seed>``; a summary
of the final evaluations goes to ``<out>/seeds.json``.

``--ray ADDRESS`` (or ``$LCE_RAY_ADDRESS``): the cluster; ``local`` starts a Ray for the run.
``search`` always needs Ray (Tune runs on it; without an address it starts a local one).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from lce_jump_env.control.tasks import task_of
from lce_jump_env.distributed import DistributedError, maybe_ray, ray_address, ray_session

from .lib.config import ALGOS, ConfigError, dump_yaml, load_config, read_yaml

METRIC = "mean_reward"

#: the search space of each algorithm: name -> (kind, arguments); every other key of the block
#: is kept from the base config
SPACES: dict[str, dict[str, tuple[str, tuple]]] = {
    "ppo": {"learning_rate": ("loguniform", (1e-4, 1e-3)),
            "gamma": ("choice", ([0.95, 0.98, 0.99],)),
            "gae_lambda": ("choice", ([0.9, 0.95, 0.98],)),
            "clip_range": ("choice", ([0.1, 0.2, 0.3],)),
            "n_epochs": ("choice", ([5, 10, 20],)),
            "ent_coef": ("choice", ([0.0, 1e-3, 1e-2],))},
    "sac": {"learning_rate": ("loguniform", (1e-4, 1e-3)),
            "gamma": ("choice", ([0.95, 0.98, 0.99],)),
            "tau": ("choice", ([0.005, 0.01, 0.02],)),
            "batch_size": ("choice", ([128, 256, 512],))},
}


def _space(algo: str) -> dict[str, Any]:
    from ray import tune

    out = {}
    for k, (kind, a) in SPACES[algo].items():
        out[k] = tune.loguniform(*a) if kind == "loguniform" else tune.choice(*a)
    return out


def _base_block(config: Path, algo: str, env_id: str) -> dict[str, Any]:
    """The block of ``env_id`` in ``config`` (validated), as written in the file."""
    load_config(config, algo, env_id)  # the errors name the problem
    return dict(read_yaml(config)[env_id])


def _last_eval(run: Path) -> float:
    """Mean return of the last evaluation of a run folder (NaN if none)."""
    import numpy as np

    p = run / "eval" / "evaluations.npz"
    if not p.is_file():
        return float("nan")
    with np.load(p) as z:
        r = z["results"]
    return float(np.mean(r[-1])) if r.size else float("nan")


def _train_argv(spec: dict[str, Any], config: Path, run: Path, seed: int) -> list[str]:
    argv = ["--algo", spec["algo"], "--env", spec["env_id"], "--config", str(config),
            "--seed", str(seed), "--run-dir", str(run), "--total-timesteps",
            str(spec["timesteps"]), "--eval-freq", str(spec["eval_freq"]),
            "--eval-episodes", str(spec["eval_episodes"]), "--n-eval-envs",
            str(spec["n_eval_envs"]), "--checkpoint-freq", str(spec["eval_freq"]),
            "--no-progress-bar"]
    if spec.get("task"):
        argv += ["--task", spec["task"]]
    if spec.get("n_envs"):
        argv += ["--n-envs", str(spec["n_envs"])]
    return argv


def train_run(spec: dict[str, Any], config: str, run: str, seed: int) -> dict[str, Any]:
    """One ``agents.train`` run into ``run`` (continued with ``--resume`` if an earlier attempt
    was interrupted there); its status and last evaluation."""
    import lce_jump_env  # noqa: F401 - registers the env ids (on a Ray worker too)

    from .lib.training import run_training as train_main

    run_p = Path(run)
    meta_p = run_p / "meta.json"
    meta = json.loads(meta_p.read_text()) if meta_p.is_file() else {}
    if meta.get("status") == "completed":
        rc = 0  # finished before an interruption of the search: kept
    elif (run_p / "model.zip").is_file() or any((run_p / "checkpoints").glob("model_*_steps.zip")):
        # an attempt killed after a save or a checkpoint continues from it
        rc = train_main(["--resume", str(run_p), "--total-timesteps", str(spec["timesteps"]),
                         "--eval-freq", str(spec["eval_freq"]), "--eval-episodes",
                         str(spec["eval_episodes"]), "--n-eval-envs", str(spec["n_eval_envs"]),
                         "--checkpoint-freq", str(spec["eval_freq"]), "--no-progress-bar"])
    else:
        if run_p.is_dir():  # an attempt killed before anything it could continue from
            shutil.rmtree(run_p)  # (the trial's own folder; agents.train never mixes runs)
        rc = train_main(_train_argv(spec, Path(config), run_p, seed))
    if rc != 0:
        raise RuntimeError(f"agents.train into {run} exited with {rc}")
    return {"run": str(run_p), "seed": seed, METRIC: _last_eval(run_p),
            "num_timesteps": json.loads(meta_p.read_text()).get("num_timesteps")}


def _trial(params: dict[str, Any], spec: dict[str, Any]) -> None:
    """A Tune trial: the base block with ``params``, trained in the trial's own run folder."""
    from ray import tune

    tid = tune.get_context().get_trial_id()
    runs = Path(spec["out"]) / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    config = runs / f"{tid}.yaml"
    block = dict(spec["base_block"], **params)
    config.write_text(dump_yaml({spec["env_id"]: block}, sort_keys=False))
    res = train_run(spec, str(config), str(runs / tid), spec["seed"])
    tune.report({METRIC: res[METRIC], "run": res["run"], "num_timesteps": res["num_timesteps"]})


def write_best(path: Path, spec: dict[str, Any], best: dict[str, Any], score: float,
               n_trials: int, command: str) -> None:
    """The best hyperparameters as an RL Zoo block over the base block, checked by reading it
    back through :func:`load_config` before it replaces ``path``."""
    block = dict(spec["base_block"])
    block.update({k: best[k] for k in SPACES[spec["algo"]]})
    head = (f"# {spec['algo'].upper()} on {spec['env_id']}"
            f"{' (task ' + spec['task'] + ')' if spec.get('task') else ''}: the best of "
            f"{n_trials} Ray Tune trials (Optuna TPE), mean evaluation return {score:.4g} after "
            f"{spec['timesteps']} steps each.\n# Searched: {', '.join(SPACES[spec['algo']])}; the "
            f"rest is the block of {spec['config_name']}.\n# Made by: {command}\n")
    text = head + dump_yaml({spec["env_id"]: block}, sort_keys=False)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    try:
        load_config(tmp, spec["algo"], spec["env_id"])
    except ConfigError:
        tmp.unlink()
        raise
    tmp.replace(path)


def cmd_search(args: argparse.Namespace, spec: dict[str, Any]) -> int:
    from ray import tune
    from ray.tune.search.optuna import OptunaSearch

    out = Path(spec["out"])
    storage = (out / "tune").resolve()
    name = "search"
    exp = storage / name
    address = ray_address(args.ray) or "local"
    restore = args.resume and tune.Tuner.can_restore(str(exp))
    if not restore and not args.resume and exp.exists():
        print(f"error: {exp} holds a search; pass --resume to continue it, or another --out",
              file=sys.stderr)
        return 2
    with ray_session(address):
        trainable = tune.with_resources(tune.with_parameters(_trial, spec=spec), {"cpu": 1})
        if restore:
            print(f"tune: resuming {exp}")
            tuner = tune.Tuner.restore(str(exp), trainable, resume_unfinished=True,
                                       resume_errored=True)
        else:
            if args.resume:
                print(f"tune: nothing to resume in {exp}; starting the search", file=sys.stderr)
            search = OptunaSearch(metric=METRIC, mode="max", seed=args.seed)
            tuner = tune.Tuner(
                trainable, param_space=_space(spec["algo"]),
                tune_config=tune.TuneConfig(search_alg=search, num_samples=args.trials,
                                            max_concurrent_trials=args.concurrent),
                run_config=tune.RunConfig(name=name, storage_path=str(storage), verbose=0))
        t0 = time.time()
        grid = tuner.fit()
    errors = [r for r in grid if r.error is not None]
    ok = [r for r in grid if r.error is None and r.metrics and METRIC in r.metrics]
    if len(ok) + len(errors) < args.trials:  # Ctrl-C: Tune saved its state and returned
        print(f"tune: interrupted after {len(ok)} of {args.trials} trial(s); the finished ones "
              f"are kept: continue with the same command and --resume", file=sys.stderr)
        return 130
    if not ok:
        print(f"error: no trial finished ({len(errors)} failed): {errors[:1]}", file=sys.stderr)
        return 1
    best = grid.get_best_result(metric=METRIC, mode="max", filter_nan_and_inf=False)
    score = float(best.metrics[METRIC])
    cmd = "python -m agents.tune " + " ".join(sys.argv[1:] if args.argv is None else args.argv)
    yaml_path = Path(args.yaml)
    write_best(yaml_path, spec, best.config, score, len(ok), cmd)
    rows = sorted(ok, key=lambda r: -float(r.metrics[METRIC]))
    summary = [{"run": r.metrics["run"], METRIC: float(r.metrics[METRIC]),
                **{k: r.config[k] for k in SPACES[spec["algo"]]}} for r in rows]
    (out / "search.json").write_text(json.dumps({"trials": summary, "best": summary[0]},
                                                indent=1))
    print(f"tune: {len(ok)} trial(s) ({len(errors)} failed) in {time.time() - t0:.0f} s; best "
          f"{METRIC} {score:.4g} ({best.metrics['run']}); wrote {yaml_path} and "
          f"{out / 'search.json'}")
    return 0 if not errors else 1


def parse_seeds(text: str) -> list[int]:
    """``"0..7"`` (inclusive) or ``"0,3,5"``."""
    m = re.fullmatch(r"\s*(\d+)\s*\.\.\s*(\d+)\s*", text)
    if m:
        a, b = int(m[1]), int(m[2])
        if b < a:
            raise ValueError(f"--seeds {text!r}: the last seed is below the first")
        return list(range(a, b + 1))
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ValueError(f"--seeds expects A..B or a comma list of whole numbers, got {text!r}"
                         ) from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {text!r}: need distinct seeds >= 0")
    return seeds


def cmd_seeds(args: argparse.Namespace, spec: dict[str, Any]) -> int:
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(spec["out"]).resolve()
    out.mkdir(parents=True, exist_ok=True)
    config = str(Path(spec["config"]).resolve())
    results: list[dict[str, Any] | None] = [None] * len(seeds)
    t0 = time.time()
    with maybe_ray(ray_address(args.ray)) as ex:
        jobs = ((spec, config, str(out / f"s{s}"), s) for s in seeds)
        for k, res in ex.imap(train_run, jobs):
            results[k] = res
            print(f"seeds: s{seeds[k]} done, {METRIC} {res[METRIC]:.4g}", flush=True)
    (out / "seeds.json").write_text(json.dumps({"spec": {k: v for k, v in spec.items()
                                                        if k != "base_block"},
                                                "runs": results}, indent=1))
    print(f"seeds: {len(seeds)} run(s) in {time.time() - t0:.0f} s; wrote {out / 'seeds.json'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.tune", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    for name in ("search", "seeds"):
        p = sub.add_parser(name)
        p.add_argument("--algo", choices=ALGOS, required=True)
        p.add_argument("--env", default="LCEBalloonJump-v0", help="registered env id")
        p.add_argument("--task", choices=["periodic", "chaotic", "height", "target_height"],
                       help="override the env id's task")
        p.add_argument("--config", help="YAML file (RL Zoo layout); default configs/<algo>.yaml")
        p.add_argument("--timesteps", type=int, help="steps per run (default: the block's)")
        p.add_argument("--n-envs", type=int, help="override n_envs")
        p.add_argument("--eval-freq", type=int, default=20_000)
        p.add_argument("--eval-episodes", type=int, default=8)
        p.add_argument("--n-eval-envs", type=int, default=4)
        p.add_argument("--out", help="folder of the runs (default runs/tune_<algo>_<env>_<task> "
                                     "or runs/seeds_...)")
        p.add_argument("--ray", metavar="ADDRESS", default=None,
                       help="the Ray cluster ('local': started for this run; default "
                            "$LCE_RAY_ADDRESS; search: else a local Ray)")
        if name == "search":
            p.add_argument("--trials", type=int, default=32)
            p.add_argument("--concurrent", type=int, default=None,
                           help="most trials at once (default: as many as the CPUs allow)")
            p.add_argument("--seed", type=int, default=0,
                           help="seed of the training runs and of the Optuna sampler")
            p.add_argument("--yaml", help="where the best block goes (default "
                                          "configs/<algo>_tuned_<task>.yaml)")
            p.add_argument("--resume", action="store_true",
                           help="continue the search in --out (finished trials kept)")
        else:
            p.add_argument("--seeds", required=True, help="A..B (inclusive) or a comma list")
    args = ap.parse_args(argv)
    args.argv = argv
    for k in ("timesteps", "n_envs", "eval_freq", "eval_episodes", "n_eval_envs", "trials",
              "concurrent"):
        v = getattr(args, k, None)
        if v is not None and v < 1:
            ap.error(f"--{k.replace('_', '-')} must be >= 1, got {v}")
    import lce_jump_env  # noqa: F401 - registers the env ids

    config = Path(args.config or Path("configs") / f"{args.algo}.yaml")
    try:
        base = _base_block(config, args.algo, args.env)
        kw = dict(base.get("env_kwargs") or {})
        if args.task:
            kw["task"] = args.task
        task = task_of(args.env, kw).name
    except (ConfigError, ValueError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    tag = f"{args.algo}_{args.env}_{task}"
    out = Path(args.out or Path("runs") / f"{'tune' if args.command == 'search' else 'seeds'}_{tag}")
    spec = dict(algo=args.algo, env_id=args.env, task=args.task, config=str(config),
                config_name=config.name, base_block=base,
                timesteps=args.timesteps or int(float(base.get("n_timesteps", 100_000))),
                n_envs=args.n_envs, eval_freq=args.eval_freq, eval_episodes=args.eval_episodes,
                n_eval_envs=args.n_eval_envs, out=str(out.resolve()),
                seed=getattr(args, "seed", 0))
    if args.command == "search":
        args.yaml = args.yaml or str(Path("configs") / f"{args.algo}_tuned_{task}.yaml")
        if not Path(args.yaml).resolve().parent.is_dir():
            print(f"error: --yaml {args.yaml}: its folder does not exist", file=sys.stderr)
            return 2
    try:
        return cmd_search(args, spec) if args.command == "search" else cmd_seeds(args, spec)
    except DistributedError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ninterrupted; continue with the same command"
              f"{' and --resume' if args.command == 'search' else ''}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
