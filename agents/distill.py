"""Distil a planner into a reactive categorical policy (DAgger with the planner's action values).

    python -m agents.distill [--expert lce_jump_env/models/fvi_period1_cycle] [--out runs/distill]
                             [--rounds 8] [--obs-noise 0] [--seed 0]

Why: the planner :mod:`agents.fvi` stabilises period 1 from the chaos (one-step lookahead on the
simulator with a learned value), but it needs the simulator at run time; a Gaussian policy fitted
to its actions by regression averages its choices away (nearby states take distant levels of the
band). Here the student is a *categorical* policy over the planner's own candidate levels, and it
learns the planner's whole vector of action values, not only its choice:

- at each decision the expert scores its ``C`` candidate levels, ``Q_c = r(F(x, a_c)) + gamma
  V(F(x, a_c))`` on the simulator's true state (a privileged expert: the student may see a noisy
  observation, the expert never does), and the student is fitted by cross-entropy to
  ``softmax((Q - max Q) / (tau * (max Q - min Q)))``, so that it learns which levels are nearly
  as good as the best (where the choice does not matter) and which are not;
- the states come from the student's own episodes (DAgger, Ross et al. 2011): round 0 follows the
  expert, round ``k`` follows the student with probability ``1 - beta_k`` per decision, and the
  data of all rounds are kept;
- the student's observation is the env's, plus the orbit's deviation features of
  :class:`lce_jump_env.control.features.OrbitFeatures` at two scales (the run's ``vec_env_wrapper``), so that
  it resolves deviations of 1e-4 near the orbit and the attractor far from it.

The student is saved as a Stable-Baselines3 PPO model on the env with ``action_levels = C``
(a ``Discrete(C)`` action space; level ``k`` is ``-1 + 2 k / (C - 1)``, the expert's
candidates): ``lce_jump_env.load_policy`` loads it, ``agents.train --resume DIR`` fine-tunes it with
PPO (the config's PPO keys), and it needs no simulator. The run folder keeps ``config.yaml``
(the Zoo block), ``model.zip`` (the best round's student), ``meta.json`` (the rounds under
``distill``: their evaluations, the wall time, the commands; the version and commit),
``distill.json`` (these settings), ``student.pt`` (the last round's student) and
``distill_data.npz`` (features and expert values of every round, to resume). A
rerun of the same command continues after the last finished round; Ctrl-C keeps every finished
round.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lce_jump_env.control.features import wrapper_transform
from lce_jump_env.control.lookahead import FVIController
from lce_jump_env.params import check_number

from .lib.config import dump_yaml, load_config
from .lib.provenance import atomic_write, command_line, provenance, save_npz, save_torch, write_json
from .lib.rounds import Rounds
from .lib.settings import settings_from_dict

__all__ = ["DistillConfig", "train", "soft_targets", "expert_values"]


@dataclass(frozen=True)
class DistillConfig:
    """Settings of :func:`train` (see the module docstring); the student's env, features and
    network come from the PPO block of ``config`` (RL Zoo layout)."""

    config: str = "configs/distill_period1_cycle.yaml"
    env_id: str = "LCEBalloonJumpCycle-v0"
    expert: str = "lce_jump_env/models/fvi_period1_cycle"
    obs_noise: float = 0.0
    rounds: int = 8
    n_envs: int = 256
    betas: tuple[float, ...] = (1.0, 0.5, 0.25, 0.1, 0.0)
    tau: float = 0.05
    epochs: int = 20
    batch_size: int = 1024
    lr: float = 1e-3
    eval_episodes: int = 64
    eval_seed: int = 10_000
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("rounds", "n_envs", "epochs", "batch_size", "eval_episodes"):
            check_number(f"DistillConfig.{name}", getattr(self, name), integer=True, low=1)
        for name in ("seed", "eval_seed"):
            check_number(f"DistillConfig.{name}", getattr(self, name), integer=True, low=0)
        check_number("DistillConfig.obs_noise", self.obs_noise, low=0)
        for name in ("tau", "lr"):
            check_number(f"DistillConfig.{name}", getattr(self, name), low=0, strict=True)
        if not self.betas or not all(isinstance(b, (int, float)) and 0 <= b <= 1
                                     for b in self.betas):
            raise ValueError(f"DistillConfig.betas must be numbers in [0, 1], got {self.betas!r}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "DistillConfig":
        return settings_from_dict(cls, d)

    def beta(self, k: int) -> float:
        """The expert's share of the decisions in round ``k`` (the last value repeats)."""
        return float(self.betas[min(k, len(self.betas) - 1)])

    def ppo(self) -> Any:
        """The PPO block of ``config`` for ``env_id`` (a :class:`agents.lib.config.TrainConfig`)."""
        return load_config(self.config, "ppo", self.env_id)


def soft_targets(Q: np.ndarray, tau: float) -> np.ndarray:
    """``softmax((Q - max Q) / (tau * (max Q - min Q)))`` over the last axis; candidates with
    ``Q = -inf`` (the simulation failed) get 0."""
    Q = np.asarray(Q, float)
    fin = np.isfinite(Q)
    hi = np.where(fin, Q, -np.inf).max(axis=-1, keepdims=True)
    lo = np.where(fin, Q, np.inf).min(axis=-1, keepdims=True)
    span = np.maximum(hi - lo, 1e-12)
    z = np.where(fin, (Q - hi) / (tau * span), -np.inf)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def expert_values(expert: FVIController) -> np.ndarray:
    """The expert's action values ``(n, C)`` at the current decision of its attached env, from
    the plant's true state (``-inf`` where a candidate's beat failed)."""
    Xn, ok = expert.beat(expert.core.snapshot())
    Q = expert.rew(Xn) + expert.gamma * expert.value(Xn)
    Q[~ok] = -np.inf
    return Q


def _pi_layers(ppo: Any) -> list[int]:
    arch = ppo.policy_kwargs.get("net_arch", [64, 64])
    pi = arch.get("pi", [64, 64]) if isinstance(arch, dict) else arch
    return [int(h) for h in pi]


class _Student:
    """The categorical MLP: SB3 ``MlpPolicy``'s policy branch (``net_arch.pi``, tanh) and action
    head, on the config's features."""

    def __init__(self, ppo: Any, n_in: int, n_out: int):
        import torch

        act = ppo.model_kwargs().get("policy_kwargs", {}).get("activation_fn", torch.nn.Tanh)
        layers: list[Any] = []
        w = n_in
        for h in _pi_layers(ppo):
            layers += [torch.nn.Linear(w, h), act()]
            w = h
        self.body = torch.nn.Sequential(*layers)
        self.head = torch.nn.Linear(w, n_out)
        self.net = torch.nn.Sequential(self.body, self.head)

    def logits(self, F: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            return self.net(torch.from_numpy(np.asarray(F, np.float32))).numpy()


def _fit(student: _Student, F: np.ndarray, T: np.ndarray, cfg: DistillConfig, gen: Any) -> float:
    """Cross-entropy of the student's levels against the soft targets ``T`` (Adam, cosine
    decay of the learning rate); the last minibatch's loss."""
    import torch

    opt = torch.optim.Adam(student.net.parameters(), lr=cfg.lr)
    Ft, Tt = torch.from_numpy(F.astype(np.float32)), torch.from_numpy(T.astype(np.float32))
    n = len(Ft)
    bs = min(cfg.batch_size, n)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, cfg.epochs * (n // bs))
    loss = torch.tensor(0.0)
    for _ in range(cfg.epochs):
        perm = torch.randperm(n, generator=gen)
        for b in range(0, n - bs + 1, bs):
            idx = perm[b:b + bs]
            logp = torch.log_softmax(student.net(Ft[idx]), dim=-1)
            loss = -(Tt[idx] * logp).sum(-1).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
    return float(loss.item())


def _episodes(cfg: DistillConfig, ppo: Any, expert: FVIController, student: _Student | None,
              beta: float, seed: int, n: int, record: bool) -> dict[str, np.ndarray]:
    """``n`` episodes (seeds ``seed ..``) of the mixture: the expert's choice with probability
    ``beta`` per decision, else the student's; with ``record`` the features and the expert's
    values of every decision. ``success``: the task's criterion at the last decision."""
    import gymnasium as gym

    kw = {k: v for k, v in ppo.env_kwargs.items() if k != "action_levels"}
    if cfg.obs_noise:
        kw["obs_noise"] = cfg.obs_noise
    venv = gym.make_vec(cfg.env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    transform = wrapper_transform(ppo.vec_env_wrapper)
    obs, _ = venv.reset(seed=seed)
    expert.attach(venv)
    rng = np.random.default_rng([seed, 11])
    Fs, Qs = [], []
    succ = np.zeros(n, bool)
    for _ in range(int(gym.spec(cfg.env_id).max_episode_steps)):
        F = transform(obs) if transform is not None else obs
        Q = expert_values(expert) if (record or beta > 0) else None
        if record:
            Fs.append(F)
            Qs.append(Q)
        use = rng.random(n) < beta
        k = np.zeros(n, np.int64)
        if use.any():
            k[use] = np.argmax(Q[use], axis=1)
        if (~use).any():
            k[~use] = np.argmax(student.logits(F[~use]), axis=1)
        obs, _, _, _, info = venv.step(expert.cands[k][:, None])
        if "is_success" in info:
            succ = np.where(info["_is_success"], info["is_success"], succ)
    venv.close()
    out = {"success": succ}
    if record:
        out["F"], out["Q"] = np.concatenate(Fs), np.concatenate(Qs)
    return out


def train(cfg: DistillConfig, out: str | Path, progress: bool = True,
          command: str | None = None) -> dict[str, Any]:
    """Run (or continue) the distillation into ``out``; returns ``meta``."""
    import torch

    out = Path(out)
    ppo = cfg.ppo()
    levels = int(ppo.env_kwargs.get("action_levels", 0))
    expert = FVIController.load(cfg.expert)
    C = len(expert.cands)
    if levels != C:
        raise ValueError(f"{cfg.config}: env_kwargs.action_levels must be the expert's "
                         f"{C} candidate levels, got {levels or None}")
    out.mkdir(parents=True, exist_ok=True)
    cpath, mpath, dpath = out / "distill.json", out / "meta.json", out / "distill_data.npz"
    if cpath.is_file():
        old = DistillConfig.from_dict(json.loads(cpath.read_text()))
        if {k: v for k, v in asdict(old).items() if k != "rounds"} != \
                {k: v for k, v in asdict(cfg).items() if k != "rounds"}:
            raise ValueError(f"{out} holds a run with other settings ({cpath}); use another "
                             "--out or the same settings")
    write_json(cpath, asdict(cfg))
    meta: dict[str, Any] = json.loads(mpath.read_text()) if mpath.is_file() else {
        "algo": "ppo", "env_id": cfg.env_id, "task": "periodic", "seed": cfg.seed,
        "segments": [], "num_timesteps": 0,
        "distill": {"expert": cfg.expert, "rounds": [], "wall_seconds": 0.0},
        **provenance(torch=torch.__version__)}
    dist = meta["distill"]
    dist.setdefault("commands", []).append(command or "agents.distill.train")
    done = len(dist["rounds"])
    if done >= cfg.rounds:
        return meta
    F_all = Q_all = None
    student = None
    if done:
        d = np.load(dpath)
        F_all, Q_all = d["F"], d["Q"]
        student = _Student(ppo, F_all.shape[1], C)
        student.net.load_state_dict(torch.load(out / "student.pt", weights_only=True))
    torch.manual_seed(cfg.seed * 1000 + done)
    gen = torch.Generator().manual_seed(cfg.seed * 1000 + done)
    runner = Rounds(meta, mpath, cfg.rounds, desc="distill rounds", score="eval_success",
                    best_name="best_eval_success", progress=progress, section="distill")

    def one_round(k: int) -> tuple[dict[str, Any], dict[str, Any]]:
        nonlocal F_all, Q_all, student
        beta = 1.0 if student is None else cfg.beta(k)
        d = _episodes(cfg, ppo, expert, student, beta, DISTILL_SEED + cfg.seed * 100_000
                      + k * cfg.n_envs, cfg.n_envs, record=True)
        F_all = d["F"] if F_all is None else np.concatenate([F_all, d["F"]])
        Q_all = d["Q"] if Q_all is None else np.concatenate([Q_all, d["Q"]])
        if student is None:
            student = _Student(ppo, F_all.shape[1], C)
        loss = _fit(student, F_all, soft_targets(Q_all, cfg.tau), cfg, gen)
        ev = float(_episodes(cfg, ppo, expert, student, 0.0, cfg.eval_seed, cfg.eval_episodes,
                             record=False)["success"].mean())
        rec = {"beta": beta, "samples": int(len(F_all)), "loss": loss,
               "rollout_success": float(d["success"].mean()), "eval_success": ev}
        save_npz(dpath, compressed=True, F=F_all, Q=Q_all)
        save_torch(student.net.state_dict(), out / "student.pt")
        if runner.improves(ev):  # the best round's student (a later one wins a tie) is the model
            export_sb3(student, ppo, cfg, out)
            rec["exported"] = True
        return rec, {"beta": beta, "loss": f"{loss:.3f}", "eval": f"{ev:.2f}",
                     "rollout": f"{rec['rollout_success']:.2f}"}

    meta = runner.run(one_round)
    if meta["status"] == "interrupted":
        print(f"\ninterrupted: {len(dist['rounds'])} rounds kept in {out}", file=sys.stderr)
    return meta


def export_sb3(student: _Student, ppo: Any, cfg: DistillConfig, out: Path) -> None:
    """Write ``student`` as the SB3 PPO model of the run folder ``out`` (``model.zip``,
    ``config.yaml`` in the layout of :mod:`agents.train`): the policy branch and the action
    head are the student's, the value branch is PPO's fresh one (for fine-tuning with
    ``agents.train --resume``)."""
    import torch
    from stable_baselines3 import PPO

    from lce_jump_env.control.features import wrap_vec_env
    from lce_jump_env.envs.vector import make_sb3_vec_env

    venv = wrap_vec_env(make_sb3_vec_env(cfg.env_id, n_envs=ppo.n_envs, **ppo.env_kwargs),
                        ppo.vec_env_wrapper)
    model = PPO(ppo.policy, venv, device="cpu", seed=cfg.seed, **ppo.model_kwargs())
    pol = model.policy
    src = [m for m in student.body if isinstance(m, torch.nn.Linear)]
    dst = [m for m in pol.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    if len(src) != len(dst):
        raise ValueError("the student's layers do not match the config's net_arch.pi")
    with torch.no_grad():
        for a, b in zip(src, dst):
            b.weight.copy_(a.weight)
            b.bias.copy_(a.bias)
        pol.action_net.weight.copy_(student.head.weight)
        pol.action_net.bias.copy_(student.head.bias)
    model.save(str(out / "model.zip"))
    venv.close()
    rec = {"algo": "ppo", "env_id": cfg.env_id, "task": "periodic", "seed": cfg.seed,
           "config_file": cfg.config}
    with atomic_write(out / "config.yaml", "w") as f:
        f.write(dump_yaml({**rec, **ppo.to_block()}, sort_keys=False))


#: first seed of the distillation's rollouts (training 0.., evaluation 10000.., benchmark
#: 20000.., agents.imitate 30000..)
DISTILL_SEED = 40_000


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.distill",
                                 description=__doc__.split("\n")[0])
    d = DistillConfig()
    ap.add_argument("--config", default=d.config, help="PPO block of the student (Zoo layout)")
    ap.add_argument("--env", default=d.env_id, help="registered env id (one decision per cycle)")
    ap.add_argument("--expert", default=d.expert, help="agents.fvi model folder")
    ap.add_argument("--out", default="runs/distill_period1_cycle", help="run folder")
    ap.add_argument("--rounds", type=int, default=d.rounds)
    ap.add_argument("--n-envs", type=int, default=d.n_envs, help="episodes per round")
    ap.add_argument("--obs-noise", type=float, default=d.obs_noise,
                    help="sensor noise of the student's observations (the expert sees the truth)")
    ap.add_argument("--tau", type=float, default=d.tau)
    ap.add_argument("--epochs", type=int, default=d.epochs)
    ap.add_argument("--eval-episodes", type=int, default=d.eval_episodes)
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--no-progress-bar", action="store_true")
    args = ap.parse_args(argv)
    try:
        cfg = DistillConfig(config=args.config, env_id=args.env, expert=args.expert,
                            obs_noise=args.obs_noise, rounds=args.rounds, n_envs=args.n_envs,
                            tau=args.tau, epochs=args.epochs, eval_episodes=args.eval_episodes,
                            seed=args.seed)
        cmd = command_line("agents.distill", argv)
        meta = train(cfg, args.out, progress=not args.no_progress_bar, command=cmd)
    except (ValueError, TypeError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for r in meta["distill"]["rounds"]:
        print(f"round {r['round']}: beta {r['beta']:.2f}, {r['samples']} samples, loss "
              f"{r['loss']:.3f}, eval success {r['eval_success']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
