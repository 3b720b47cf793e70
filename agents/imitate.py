"""DAgger: distil the model-predictive controller into an SB3 PPO policy, then fine-tune by PPO.

    python -m agents.imitate --env LCEBalloonJump-v0 [--config configs/ppo.yaml] [--rounds 4]
        [--n-envs 16] [--seed 0] [--run-dir DIR] [--h-target 5.89]
    python -m agents.train --resume DIR [--total-timesteps N]      # PPO fine-tuning afterwards

Round 0 runs the expert (:class:`lce_jump_env.control.mpc.MPCController`) itself; every later round runs the
current policy and asks the expert, at every state the *policy* visits, what it would do
(Ross, Gordon & Bagnell 2011). The expert plans from the state alone (no warm start, the same
candidate noise at every plan) and pays ``--w-prior * (a - policy(s))**2`` for departing from
the policy's action, so where many actions are equally good it keeps the policy's (guided
policy search): without that, the labels of a flat score are noise. After each round the policy network of an SB3 ``PPO`` model (the
architecture of the config block) is fitted to all labels so far: the action mean by mean
squared error, the value head to the discounted normalised returns of the rollouts, so that a
PPO run continuing from it starts with a sensible critic. The observation and return
statistics go into a ``VecNormalize`` saved beside the model.

The run folder has the layout of :mod:`agents.train` (``config.yaml``, ``command.txt``,
``meta.json``, ``model.zip``, ``vecnormalize.npz``), so ``agents.train --resume`` continues it
with PPO and ``agents.evaluate`` / the benchmark load it as they load any PPO model. Each
round's labels are saved as ``dagger/round_<r>.npz`` as soon as the round ends; rerunning the
command skips the rounds on disk (Ctrl-C loses at most the round in progress).

``--expert table`` takes a shipped (or any) :mod:`agents.tabulate` model as the teacher
(``table_period1_apex``, ``table_period2_cycle``: from the chaos to the orbit, no simulator at
run time); it runs the table's own batch controller, whose filter is told the action the
*policy* took. A config with ``normalize: false`` fits the policy on the observations as they
are (no ``VecNormalize``), so that ``agents.train --init-from DIR`` (and RL Zoo's ``-i
DIR/model.zip``) continues it with PPO; with ``obs_mode`` ``"orbit"`` / ``"orbit_state"``
the rollouts run on the env's state observation, which the teacher reads, and the policy is
shown the orbit's coordinates made from it (as the env makes them).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from lce_jump_env.control import mpc as planner
from lce_jump_env.control.normalizer import NPZ_NAME, save_vecnormalize
from lce_jump_env.control.tasks import task_of

from .lib.config import ConfigError, dump_yaml, load_config
from .lib.provenance import atomic_write, command_line, provenance, save_npz, write_json

#: first seed of the DAgger rollouts (apart from training 0.., evaluation 10000.., benchmark 20000..)
DAGGER_SEED = 30_000


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m agents.imitate", description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="LCEBalloonJump-v0", help="registered env id")
    ap.add_argument("--config", default="configs/ppo.yaml", help="PPO config (RL Zoo layout)")
    ap.add_argument("--rounds", type=int, default=4, help="DAgger rounds (round 0: the expert acts)")
    ap.add_argument("--n-envs", type=int, default=16, help="episodes per round")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--run-dir", help="run folder (default runs/dagger_<env>_s<seed>)")
    ap.add_argument("--h-target", type=_height_or_none, default=planner.PERIODIC_TARGET,
                    help=f"apex height the expert targets, or 'none' (default {planner.PERIODIC_TARGET}: "
                         "the least unstable period-1 orbit)")
    ap.add_argument("--w-pair", type=float, default=1.0,
                    help="expert: weight of repeating returns (0 for the height task)")
    ap.add_argument("--candidates", type=int, default=128, help="expert: CEM candidates")
    ap.add_argument("--horizon", type=int, default=8, help="expert: planned beating cycles")
    ap.add_argument("--w-prior", type=float, default=2.0,
                    help="expert: cost of departing from the policy's action (guided search; 0: "
                         "plain DAgger)")
    ap.add_argument("--epochs", type=int, default=40, help="fitting epochs per round")
    ap.add_argument("--fit-near", type=float, metavar="Z",
                    help="with obs_mode 'orbit' / 'orbit_state': fit the action only to the "
                         "labels of states within Z of the orbit in each of its four scaled "
                         "deviations (1: 1e-2; region-restricted: the chaos brings the state "
                         "there); default: every label")
    ap.add_argument("--far-label", type=float, metavar="A",
                    help="with --fit-near: fit the action to the constant A (e.g. 0, the "
                         "nominal light: the chaos itself brings the state near) at the other "
                         "states instead of leaving them out")
    ap.add_argument("--log-std", type=float, default=-2.0,
                    help="log standard deviation of the fitted policy (PPO's exploration)")
    ap.add_argument("--expert", choices=["mpc", "section_ogy", "fvi", "table"], default="mpc",
                    help="the teacher: the CEM planner, OGY on the full section map (cycle "
                         "variant; clean labels near the h = 2.505 orbit), the one-step "
                         "lookahead of an agents.fvi value (cycle variant; see --fvi-model), or "
                         "an agents.tabulate table (see --table-model)")
    ap.add_argument("--table-model", default="table_period1_apex",
                    help="with --expert table: the agents.tabulate folder or shipped model name "
                         "(trained on the same env as --env)")
    ap.add_argument("--table-margin", type=float, default=0.0,
                    help="with --expert table, from round 1: label the candidate nearest the "
                         "policy's action among those whose lookahead value is within this of "
                         "the best (guided, like --w-prior; 0: the table's own action)")
    ap.add_argument("--fvi-model", default="lce_jump_env/models/fvi_period1_cycle",
                    help="with --expert fvi: the agents.fvi run or model folder")
    ap.add_argument("--curriculum", metavar="POOL",
                    help="start the rollouts on this start-state pool (agents.curriculum); kept in "
                         "the run so that agents.train --resume continues with the curriculum")
    ap.add_argument("--curriculum-depth", type=int, default=60)
    ap.add_argument("--curriculum-default", type=float, default=0.2,
                    help="for the PPO run that resumes this one")
    ap.add_argument("--no-progress-bar", action="store_true")
    args = ap.parse_args(argv)
    if args.fit_near is not None and not 0 < args.fit_near <= 10:
        ap.error(f"--fit-near must be in (0, 10] (the orbit coordinates' bound), got "
                 f"{args.fit_near}")
    if args.far_label is not None and (args.fit_near is None or not -1 <= args.far_label <= 1):
        ap.error(f"--far-label needs --fit-near and a value in [-1, 1], got {args.far_label}")
    for name in ("rounds", "n_envs", "candidates", "epochs", "horizon"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    return args


def _height_or_none(s: str) -> float | None:
    if s.lower() == "none":
        return None
    try:
        return float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a height or 'none', got {s!r}") from None


class FVIExpert:
    """The one-step lookahead of an :mod:`agents.fvi` value as a batch expert: deterministic
    labels from the chaos to the orbit (cycle variant)."""

    def __init__(self, folder: str | Path):
        from lce_jump_env.control.lookahead import FVIController

        self.ctrl = FVIController.load(folder)
        self.cfg = f"FVIController({Path(folder).name}, {self.ctrl.cands.size} actions)"

    def attach(self, venv: Any) -> None:
        self.ctrl.attach(venv)

    def reset(self, seeds: Any) -> None:
        pass

    def act_batch(self, obs: np.ndarray, infos: Any, prior: Any = None) -> np.ndarray:
        return self.ctrl.act_batch(obs)


class SectionExpert:
    """The full-section-map OGY (:class:`lce_jump_env.control.controllers.SectionOGY`) as a batch expert:
    clean, deterministic labels near the orbit (and the nominal light elsewhere)."""

    def __init__(self, env_id: str):
        from lce_jump_env.control.controllers import SectionOGY, section_model

        self.ctrl = SectionOGY(section_model(env_id), window=1.0)
        self.cfg = f"SectionOGY(K={self.ctrl.model.K.round(2).tolist()}, window=1)"

    def attach(self, venv: Any) -> None:
        pass

    def reset(self, seeds: Any) -> None:
        pass

    def act_batch(self, obs: np.ndarray, infos: Any, prior: Any = None) -> np.ndarray:
        return np.stack([self.ctrl.act(o, {}) for o in obs])


class TableExpert:
    """An :mod:`agents.tabulate` table policy as a batch expert: its own batch controller
    (:class:`lce_jump_env.control.beattable.TableLookahead`, with the table's filter if it has
    one), reset at every round; :meth:`taken` tells the filter the action actually taken. The
    env ``env_id`` must pose the table's problem (its start may differ: a table of
    ``LCEBalloonJumpApex-v0`` teaches on ``LCEBalloonJumpApexCapture-v0``)."""

    def __init__(self, model: str | Path, env_id: str, margin: float = 0.0):
        from lce_jump_env.control.policies import TablePolicy, check_env, load_policy

        if not np.isfinite(margin) or margin < 0:
            raise ValueError(f"--table-margin must be a finite value >= 0, got {margin}")
        #: with a policy's action (the prior), the label is the candidate nearest it among
        #: those whose lookahead value is within ``margin`` of the best (0: the table's own)
        self.margin = float(margin)

        pol = load_policy(model)
        if not isinstance(pol, TablePolicy):
            raise TypeError(f"--table-model {model!r} is not an agents.tabulate table "
                             f"({type(pol).__name__})")
        import gymnasium as gym

        env = gym.make(env_id)  # the same plant and task; the start may differ (capture)
        try:
            check_env(pol, env)
        except ValueError as e:
            raise ValueError(f"--table-model: {e}") from None
        finally:
            env.close()
        self.pol = pol
        self.ctrl: Any = None
        self.cfg = f"TablePolicy({Path(pol.folder).name}: {pol.description})"

    def attach(self, venv: Any) -> None:
        pass

    def reset(self, seeds: Any) -> None:
        self.ctrl = self.pol.batch(len(seeds))
        self.ctrl.reset(list(seeds))

    def act_batch(self, obs: np.ndarray, infos: Any, prior: Any = None) -> np.ndarray:
        if prior is None or self.margin == 0:
            return np.asarray(self.ctrl.act_batch(obs), np.float64)
        c = self.ctrl
        fv = c.fvi
        x = c.estimate(obs)
        Xn, ok, _ = c.table.predict(x)
        Q = fv.rew(Xn) + fv.gamma * fv.value(Xn)  # as beattable.best_candidate scores them
        Q[~ok] = -np.inf
        good = Q >= Q.max(axis=1, keepdims=True) - self.margin
        far = np.abs(fv.cands[None, :] - np.asarray(prior, np.float64).reshape(-1, 1))
        a = fv.cands[np.argmin(np.where(good, far, np.inf), axis=1)].astype(np.float64)
        if c.hold_q > 0:  # the table's own hold near the orbit
            near = fv.rew.q(x) < c.hold_q
            hold = (np.clip(-((x - fv.rew.xs) * fv.K).sum(-1), -1.0, 1.0) if fv.K.ndim == 1
                    else fv.hold_law(x))
            a = np.where(near, hold, a)
        if c.filter is not None:
            c.filter.record(a)
        return a[:, None]

    def taken(self, a: np.ndarray) -> None:
        """The actions the env stepped with (the filter predicts the beat from them)."""
        if getattr(self.ctrl, "filter", None) is not None:
            self.ctrl.filter.record(np.clip(np.asarray(a, np.float64).reshape(-1), -1, 1))


def rollout_round(env_id: str, env_kwargs: dict[str, Any], expert: Any, policy, seed: int,
                  n: int, progress: bool, transform=None, starts=None) -> dict[str, np.ndarray]:
    """One episode per env: the policy acts (the expert if ``policy`` is None); every state
    is labelled with the expert's action. ``transform`` maps raw observations to the policy's
    (a config's ``vec_env_wrapper``); ``starts`` (a :class:`agents.curriculum.StartSampler`)
    draws the start states. Returns obs (transformed), labels, rewards, successes."""
    import gymnasium as gym
    from tqdm import tqdm

    steps = int(gym.spec(env_id).max_episode_steps)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **env_kwargs)
    opts = None
    if starts is not None:
        starts.p_default = 0.0
        opts = {"state": np.array([starts(i)["state"] for i in range(n)]), "warmup": 0.0}
    obs, info = venv.reset(seed=seed, options=opts)
    tf = transform or (lambda o: o)
    expert.attach(venv)
    expert.reset(list(range(seed, seed + n)))
    O, A, R = [], [], []
    succ = np.zeros(n, bool)
    for _ in tqdm(range(steps), desc=f"rollout seeds {seed}..", disable=not progress, leave=False):
        a_pol = None if policy is None else np.asarray(policy(tf(obs)), float).reshape(n, -1)
        prior = None if a_pol is None else np.clip(a_pol[:, 0], -1, 1)
        a_exp = np.clip(expert.act_batch(obs, [], prior=prior), -1, 1).reshape(n, -1)
        a = a_exp if a_pol is None else a_pol
        O.append(tf(obs).copy())
        A.append(a_exp)
        if hasattr(expert, "taken"):
            expert.taken(a)
        obs, r, term, trunc, info = venv.step(np.asarray(a, np.float32).reshape(n, -1))
        R.append(r)
        if "is_success" in info:
            succ = np.asarray(info["is_success"], bool)
        if (term | trunc).any():
            break
    venv.close()
    return {"obs": np.array(O), "act": np.array(A), "rew": np.array(R), "success": succ}


def discounted(rew: np.ndarray, gamma: float) -> np.ndarray:
    """Discounted return-to-go of (T, n) rewards, zero after the episode's end."""
    out = np.zeros_like(rew)
    acc = np.zeros(rew.shape[1])
    for t in range(rew.shape[0] - 1, -1, -1):
        acc = rew[t] + gamma * acc
        out[t] = acc
    return out


def fit(model, vn, data: list[dict[str, np.ndarray]], gamma: float, epochs: int, seed: int,
        log_std: float, near: float | None = None, far_label: float | None = None
        ) -> dict[str, float]:
    """Fit ``model.policy`` (actor mean and critic) to the labels; set ``vn``'s statistics
    (``vn`` None: no ``VecNormalize``, the observations and returns as they are). ``near``
    (observations in the orbit's coordinates): the actor is fitted only to the labels of the
    states whose four deviations are all below it in magnitude (the critic to all); with
    ``far_label`` the actor is fitted to that constant action at the other states instead."""
    import torch as th

    obs = np.concatenate([d["obs"].reshape(-1, d["obs"].shape[-1]) for d in data])
    act = np.concatenate([d["act"].reshape(-1, d["act"].shape[-1]) for d in data])
    w_pi = np.ones(len(obs)) if near is None else (np.abs(obs[:, :4]) < near).all(1) * 1.0
    if near is not None and far_label is not None:
        act = np.where(w_pi[:, None] > 0, act, far_label)
        w_pi = np.ones(len(obs))
    rets = [discounted(d["rew"], gamma) for d in data]
    flat_ret = np.concatenate([r.ravel() for r in rets])
    if vn is None:
        val, xin = flat_ret, obs
    else:
        if vn.norm_obs:
            vn.obs_rms.mean = obs.mean(0)
            vn.obs_rms.var = obs.var(0) + 1e-8
            vn.obs_rms.count = float(len(obs))
        # VecNormalize scales rewards by the std of the running discounted return
        vn.ret_rms.mean, vn.ret_rms.var, vn.ret_rms.count = 0.0, float(flat_ret.var() + 1e-8), float(flat_ret.size)
        scale = np.sqrt(vn.ret_rms.var + vn.epsilon)
        val, xin = flat_ret / scale, vn.normalize_obs(obs)
    x = th.as_tensor(xin, dtype=th.float32)
    y = th.as_tensor(act, dtype=th.float32)
    v = th.as_tensor(val, dtype=th.float32)
    wp = th.as_tensor(w_pi, dtype=th.float32)
    pol = model.policy
    opt = th.optim.Adam(pol.parameters(), lr=1e-3)
    gen = th.Generator().manual_seed(seed)
    bs = 256
    for ep in range(epochs):
        perm = th.randperm(len(x), generator=gen)
        for i in range(0, len(x), bs):
            j = perm[i:i + bs]
            feat = pol.extract_features(x[j])
            lat_pi, lat_vf = pol.mlp_extractor(feat)
            mean = th.clamp(pol.action_net(lat_pi), -1.5, 1.5)
            loss_pi = (((mean - y[j]) ** 2).mean(-1) * wp[j]).sum() / wp[j].sum().clamp(min=1.0)
            loss_v = ((pol.value_net(lat_vf).squeeze(-1) - v[j]) ** 2).mean()
            opt.zero_grad()
            (loss_pi + 0.5 * loss_v).backward()
            opt.step()
    with th.no_grad():
        pol.log_std.fill_(log_std)
        feat = pol.extract_features(x)
        lat_pi, lat_vf = pol.mlp_extractor(feat)
        fitted = wp > 0
        mse = float(((th.clamp(pol.action_net(lat_pi), -1, 1) - y)[fitted] ** 2).mean())
        vmse = float(((pol.value_net(lat_vf).squeeze(-1) - v) ** 2).mean())
    return {"samples": len(x), "fitted": int(fitted.sum()), "action_mse": mse,
            "value_mse": vmse, "label_var": float(y[fitted].var())}


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        cfg = load_config(args.config, "ppo", args.env)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    import torch as th
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from lce_jump_env.envs.vector import make_sb3_vec_env

    th.set_num_threads(1)
    th.manual_seed(args.seed)
    run = Path(args.run_dir or Path("runs") / f"dagger_{args.env}_s{args.seed}")
    (run / "dagger").mkdir(parents=True, exist_ok=True)
    cmd = command_line("agents.imitate", argv)
    with open(run / "command.txt", "a") as f:
        f.write(cmd + "\n")
    task = task_of(cfg.env_id, cfg.env_kwargs)
    rec = {"algo": "ppo", "env_id": cfg.env_id, "task": task.name, "seed": args.seed,
           "config_file": args.config}
    starts = None
    if args.curriculum:
        from .lib.starts import StartSampler

        try:
            starts = StartSampler.load(args.curriculum, max_depth=args.curriculum_depth,
                                       p_default=0.0, seed=args.seed, progress=1.0)
        except (FileNotFoundError, ValueError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        rec["curriculum"] = {"pool": str(args.curriculum), "max_depth": args.curriculum_depth,
                             "p_default": args.curriculum_default}
    with atomic_write(run / "config.yaml", "w") as f:
        f.write(dump_yaml({**rec, **cfg.to_block()}, sort_keys=False))

    from lce_jump_env.control.features import wrap_vec_env, wrapper_transform

    venv = wrap_vec_env(make_sb3_vec_env(cfg.env_id, n_envs=cfg.n_envs, **cfg.env_kwargs),
                        cfg.vec_env_wrapper)
    transform = wrapper_transform(cfg.vec_env_wrapper)
    roll_kwargs = dict(cfg.env_kwargs)
    mode = roll_kwargs.pop("obs_mode", "state")
    if mode != "state":  # the rollouts show the teacher the state; the policy its orbit's view
        from lce_jump_env.envs.orbit import orbit_observation

        if transform is not None:
            print("error: obs_mode 'orbit' and a vec_env_wrapper: not both", file=sys.stderr)
            return 2
        orbit, full = venv.settings.orbit, mode == "orbit_state"
        transform = lambda o: orbit_observation(o, orbit, full)
    if args.fit_near is not None and mode == "state":
        print("error: --fit-near needs obs_mode 'orbit' or 'orbit_state' in the config's "
              "env_kwargs (it reads the orbit's coordinates)", file=sys.stderr)
        return 2
    gamma = float(cfg.algo_kwargs.get("gamma", 0.99))
    vn = None
    if cfg.normalize is not None or args.expert != "table":  # (the older experts: always)
        norm = dict(cfg.normalize or {"norm_obs": True, "norm_reward": True})
        norm.setdefault("gamma", gamma)
        vn = VecNormalize(venv, **norm)
    model = PPO(cfg.policy, vn or venv, seed=args.seed, device="cpu", **cfg.model_kwargs())
    if args.expert == "table":
        try:
            expert = TableExpert(args.table_model, cfg.env_id, args.table_margin)
        except (FileNotFoundError, TypeError, ValueError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    elif args.expert == "section_ogy":
        expert = SectionExpert(cfg.env_id)
    elif args.expert == "fvi":
        try:
            expert = FVIExpert(args.fvi_model)
        except FileNotFoundError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    else:
        expert = planner.expert_for(cfg.env_id, cfg.env_kwargs, args.h_target, args.candidates,
                            args.horizon, args.w_pair, w_prior=args.w_prior, warm_start=False,
                            common_noise=True)

    def policy(obs: np.ndarray) -> np.ndarray:
        a, _ = model.predict(obs if vn is None else vn.normalize_obs(obs), deterministic=True)
        return np.asarray(a)

    meta: dict[str, Any] = {**provenance(), "algo": "ppo", "env_id": cfg.env_id,
                            "task": task.name, "seed": args.seed, "segments": [],
                            "dagger": {"rounds": [], "expert": str(expert.cfg)}}
    data: list[dict[str, np.ndarray]] = []
    t_all = time.time()
    status = "completed"
    try:
        for r in range(args.rounds):
            path = run / "dagger" / f"round_{r}.npz"
            t0 = time.time()
            if path.is_file():
                d = dict(np.load(path))
                src = "loaded"
            else:
                seed = DAGGER_SEED + 1000 * args.seed + r * args.n_envs
                d = rollout_round(cfg.env_id, roll_kwargs, expert, None if r == 0 else policy,
                                  seed, args.n_envs, not args.no_progress_bar, transform, starts)
                save_npz(path, compressed=True, **d)
                src = "collected"
            data.append(d)
            stats = fit(model, vn, data, gamma, args.epochs, args.seed + r, args.log_std,
                        args.fit_near, args.far_label)
            stats.update({"round": r, "actor": "expert" if r == 0 else "policy", "source": src,
                          "success_rate_of_actor": float(d["success"].mean()),
                          "wall_seconds": round(time.time() - t0, 1)})
            meta["dagger"]["rounds"].append(stats)
            print(f"round {r} ({stats['actor']}, {src}): success {stats['success_rate_of_actor']:.0%} "
                  f"of {d['success'].size}, {stats['samples']} labels ({stats['fitted']} "
                  f"fitted), action mse "
                  f"{stats['action_mse']:.4f} (label var {stats['label_var']:.3f}), "
                  f"{stats['wall_seconds']:.0f} s", flush=True)
            model.save(str(run / "model.zip"))
            if vn is not None:
                save_vecnormalize(vn, run / NPZ_NAME)
    except KeyboardInterrupt:
        status = "interrupted"
        print("\ninterrupted; the finished rounds are saved. Rerun the same command to continue.")
    wall = time.time() - t_all
    meta["dagger"]["wall_seconds"] = round(wall, 1)
    meta["num_timesteps"] = 0
    meta["status"] = status
    write_json(run / "meta.json", meta)
    follow = (f"--init-from {run} --algo ppo --env {cfg.env_id} --config {args.config}"
              if vn is None else f"--resume {run} --total-timesteps N")
    print(f"{status}: DAgger in {wall:.0f} s; model in {run}. Fine-tune with PPO:\n"
          f"  python -m agents.train {follow}")
    return 130 if status == "interrupted" else 0


if __name__ == "__main__":
    sys.exit(main())
