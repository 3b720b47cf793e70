"""Fitted value iteration on the env's exact one-beat model: model-based RL for period-1 jumping.

    python -m agents.fvi [--out runs/fvi_period1_cycle] [--rounds 8] [--seed 0]
    python -m agents.fvi --out DIR --rounds N        # continues a run after its last saved round

Why: holding the period-1 orbit (h = 2.505, section-map multiplier -2.34) needs a feedback on
deviations of about 1e-3 (one-step lookahead holds 100 % of starts perturbed by 1e-3, about 40 %
at 3e-3: :func:`hold_window`), and the chaos never comes that close by itself, so a controller
must *target* the orbit from afar (Shinbrot et al. 1990). Model-free PPO and SAC do not find
such a policy (``agents/benchmark_notes.md``). Here the environment's model is used the way
planning RL uses it (Sutton & Barto, ch. 8; Ernst et al. 2005 for fitted iteration):

- the state is the section state ``x = (y, ydot, r, phi)`` at a maximum of ``r``, where the
  one-decision-per-cycle env (``decision='cycle'``) acts; ``x' = F(x, a)`` is one beat (or
  ``(y, r, rdot, phi)`` at an apex, with ``env_kwargs={"decision": "apex"}``: one jump);
- the reward is ``exp(-q(x')/rho)``, ``q`` the LQR cost-to-go of the deviation from the orbit
  and ``rho`` the ``q`` at which the LQR's action reaches the band's edge;
- ``V`` (an MLP of the scaled deviation and ``log q``) is fitted to
  ``max_a [r(F(x, a)) + gamma V(F(x, a))]`` over ``n_candidates`` actions, on states of the
  attractor under random light, near the orbit, and (each later round) those the current
  policy visits with ``explore_eps`` random actions (the data grow as in DAgger);
- the policy is one-step lookahead: simulate the ``n_candidates`` actions for one beat on
  copies of the env's core (21 beats per decision; the MPC of :mod:`lce_jump_env.control.mpc` simulates
  about 4,600) and take the best ``r + gamma V``.

Each round is evaluated on seeds ``eval_seed ..`` (not the benchmark's); the best round's value
net is ``best_value.pt``. The run folder keeps ``config.json``, ``meta.json`` (rounds, their
evaluations, the wall time, the command, the package version and commit), ``value.pt``,
``best_value.pt``, ``model.json`` (what the controller needs besides the net) and ``data.npz``
(the transitions, for resuming; not needed to act) and ``rng.pt`` (the minibatch generator's
state, so that a resumed run is bit-identical to an uninterrupted one). A rerun of the same
command continues after the last finished round; Ctrl-C or a SIGTERM keeps every
finished round and writes the status.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lce_jump_env.control import lookahead
from lce_jump_env.control.controllers import rollout, section_model
from lce_jump_env.control.lookahead import (
    OneBeat,
    OrbitReward,
    check_section_env,
    plant_for_fvi,
    value_net,
)
from lce_jump_env.control.section import DEVIATION_WEIGHTS, full_states
from lce_jump_env.params import check_number

from .lib.provenance import command_line, export_files, save_npz, save_torch, write_json
from .lib.rounds import Rounds
from .lib.settings import (
    check_fitting_settings,
    load_settings_file,
    open_run,
    restore_generator,
    run_meta,
    save_generator,
    settings_from_dict,
)
from .lib.valuefit import fit_value

__all__ = ["FVIConfig", "train", "export", "hold_window"]


@dataclass(frozen=True)
class FVIConfig:
    """Settings of :func:`train` (see the module docstring)."""

    env_id: str = "LCEBalloonJumpCycle-v0"
    #: the env's options (the task that evaluates the rounds: ``{"task_kwargs": {"period": 2}}``)
    env_kwargs: dict = field(default_factory=dict)
    #: the orbit the reward targets: ``{}`` the period-1 one (h = 2.505) held by the section LQR;
    #: ``{"period": k, "action": a}`` a stable period-k orbit of the constant ``a``
    #: (:func:`lce_jump_env.control.lookahead.periodic_cost`), held by that constant
    orbit: dict = field(default_factory=dict)
    n_candidates: int = 21
    gamma: float = 0.95
    rounds: int = 8
    iters_first: int = 30
    iters: int = 15
    epochs: int = 6
    batch_size: int = 2048
    lr: float = 1e-3
    hidden: int = 256
    n_random_envs: int = 256
    n_near: int = 8000
    n_policy_envs: int = 128
    explore_eps: float = 0.2
    p_zero: float = 0.3
    eval_episodes: int = 20
    eval_seed: int = 10_000
    seed: int = 0

    def __post_init__(self) -> None:
        check_fitting_settings(self)
        for name in ("env_kwargs", "orbit"):
            if not isinstance(getattr(self, name), dict):
                raise TypeError(f"FVIConfig.{name} must be a dict, got {getattr(self, name)!r}")
        if self.orbit:
            bad = sorted(set(self.orbit) - {"period", "action"})
            if bad or "period" not in self.orbit or "action" not in self.orbit:
                raise ValueError(f"FVIConfig.orbit must be {{}} or {{'period': k, 'action': a}}, "
                                 f"got {self.orbit!r}")
            check_number("FVIConfig.orbit['period']", self.orbit["period"], integer=True, low=1)
            check_number("FVIConfig.orbit['action']", self.orbit["action"], low=-1, high=1)
        check_number("FVIConfig.n_candidates", self.n_candidates, integer=True, low=2)
        check_number("FVIConfig.n_near", self.n_near, integer=True, low=0)
        check_number("FVIConfig.p_zero", self.p_zero, low=0, high=1)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "FVIConfig":
        return settings_from_dict(cls, d)


# ----------------------------------------------------------------------------------------------
# training
# ----------------------------------------------------------------------------------------------
def _collect(env_id: str, n: int, seed: int, ctrl: Any = None, p_zero: float = 0.3,
             env_kwargs: dict | None = None) -> dict[str, np.ndarray]:
    """Snapshots of every decision of one episode on each of ``n`` envs: random light
    (``U(-1, 1)``, nominal with probability ``p_zero``) or ``ctrl``'s actions."""
    import gymnasium as gym

    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        **(env_kwargs or {}))
    venv.reset(seed=seed)
    core = plant_for_fvi(venv)
    if ctrl is not None:
        ctrl.attach(venv)
    rng = np.random.default_rng([seed, 5])
    snaps = []
    for _ in range(int(gym.spec(env_id).max_episode_steps)):
        snaps.append(core.snapshot())
        if ctrl is None:
            a = rng.uniform(-1, 1, (n, 1))
            a[rng.random(n) < p_zero] = 0.0
        else:
            a = ctrl.act_batch(None)
        venv.step(a.astype(np.float32))
    venv.close()
    return {k: np.concatenate([s[k] for s in snaps]) for k in snaps[0]}


def _near_orbit(env_id: str, xs: np.ndarray, n: int, seed: int,
                env_kwargs: dict | None = None) -> dict[str, np.ndarray]:
    """Snapshots of ``n`` section states near the orbit (deviations 1e-3 .. 1e-1 times
    :data:`~lce_jump_env.control.section.DEVIATION_WEIGHTS`; around each of its states in turn when ``xs``
    holds several)."""
    import gymnasium as gym

    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        **(env_kwargs or {}))
    core = plant_for_fvi(venv)
    cols, decision = check_section_env(core, env_id), core.config.decision
    rng = np.random.default_rng([seed, 3])
    sc = rng.choice([1e-3, 3e-3, 1e-2, 3e-2, 1e-1], n)[:, None] * DEVIATION_WEIGHTS[cols]
    pts = np.asarray(xs, float)
    centre = pts if pts.ndim == 1 else pts[np.arange(n) % len(pts)]
    X = centre + sc * rng.standard_normal((n, 4))
    st = full_states(X, decision)
    venv.reset(seed=seed, options={"state": st, "warmup": 0.0})
    snap = plant_for_fvi(venv).snapshot()
    venv.close()
    return snap


def _success(env_id: str, ctrl: Any, seed: int, n: int,
             env_kwargs: dict | None = None) -> tuple[float, float]:
    eps = rollout(env_id, ctrl, seed, n, env_kwargs=env_kwargs)
    return float(np.mean([bool(e.success) for e in eps])), float(np.mean([e.ret for e in eps]))


def train(cfg: FVIConfig, out: str | Path, progress: bool = True,
          command: str | None = None) -> dict[str, Any]:
    """Run (or continue) fitted value iteration into ``out``; returns ``meta``."""
    import gymnasium as gym
    import torch

    out, cpath, mpath, finished = open_run(cfg, out)
    if finished is not None:
        return finished  # nothing to add: leave the run as it is
    write_json(cpath, asdict(cfg))
    venv = gym.make_vec(cfg.env_id, num_envs=1, vectorization_mode="vector_entry_point",
                        **cfg.env_kwargs)
    cols = check_section_env(plant_for_fvi(venv), cfg.env_id)
    config = plant_for_fvi(venv).config
    venv.close()
    #: wall_seconds_total counts every invocation from start to end (data, fits, evaluations)
    meta = run_meta(mpath, "fvi", cfg.env_id, command or "agents.fvi.train",
                    torch=torch.__version__)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    cands = np.linspace(-1, 1, cfg.n_candidates).astype(np.float32)
    beat = OneBeat(config, cands)
    mfile, dfile = out / "model.json", out / "data.npz"
    if meta["rounds"]:
        model = json.loads(mfile.read_text())
        d = np.load(dfile)
        X, Xn, ok = d["X"], d["Xn"], d["ok"]
        net = value_net(cfg.hidden)
        net.load_state_dict(torch.load(out / "value.pt", weights_only=True))
        restore_generator(gen, out)  # the minibatch order carries on where the last round left it
    else:
        orbit = (lookahead.periodic_cost(cfg.env_id, int(cfg.orbit["period"]),
                                         float(cfg.orbit["action"]), cfg.env_kwargs)
                 if cfg.orbit else lookahead.lqr_cost(cfg.env_id, cfg.env_kwargs))
        model = {**orbit, "gamma": cfg.gamma,
                 "n_candidates": cfg.n_candidates, "hidden": cfg.hidden, "env_id": cfg.env_id}
        if cfg.env_kwargs:
            model["env_kwargs"] = cfg.env_kwargs
        snaps = [_collect(cfg.env_id, cfg.n_random_envs, cfg.seed * 1000 + 1, p_zero=cfg.p_zero,
                          env_kwargs=cfg.env_kwargs)]
        if cfg.n_near:
            snaps.append(_near_orbit(cfg.env_id, np.asarray(model["x_star"]), cfg.n_near,
                                     cfg.seed * 1000 + 2, cfg.env_kwargs))
        snap = {k: np.concatenate([s[k] for s in snaps]) for k in snaps[0]}
        X = snap["S"][:, cols].copy()
        model["scale"] = X.std(axis=0).tolist()
        Xn, ok = beat(snap)
        net = value_net(cfg.hidden)
    rew = OrbitReward(model)
    write_json(mfile, model)
    runner = Rounds(meta, mpath, cfg.rounds, desc="fvi rounds", score="eval_success",
                    best_name="best_eval_success", progress=progress)

    def one_round(rnd: int) -> tuple[dict[str, Any], dict[str, Any]]:
        nonlocal X, Xn, ok
        if rnd > 0:  # states the current policy visits, with exploration
            ctrl = lookahead.FVIController(net, model, explore_eps=cfg.explore_eps,
                                           seed=cfg.seed + rnd)
            snap = _collect(cfg.env_id, cfg.n_policy_envs, cfg.seed * 1000 + 100 + rnd, ctrl,
                            env_kwargs=cfg.env_kwargs)
            Xn2, ok2 = beat(snap)
            X = np.concatenate([X, snap["S"][:, cols]])
            Xn, ok = np.concatenate([Xn, Xn2]), np.concatenate([ok, ok2])
        loss = fit_value(net, rew, X, Xn, ok, cfg, cfg.iters_first if rnd == 0 else cfg.iters,
                         gen)
        net.eval()
        succ, ret = _success(cfg.env_id, lookahead.FVIController(net, model), cfg.eval_seed,
                             cfg.eval_episodes, cfg.env_kwargs)
        save_torch(net.state_dict(), out / "value.pt")
        if runner.improves(succ):
            save_torch(net.state_dict(), out / "best_value.pt")
        save_npz(dfile, X=X, Xn=Xn, ok=ok)
        save_generator(gen, out)
        return ({"states": int(len(X)), "loss": round(loss, 5), "eval_success": succ,
                 "eval_return": round(ret, 2)},
                {"eval_success": f"{succ:.2f}", "states": len(X)})

    return runner.run(one_round)


def export(run: str | Path, dest: str | Path) -> Path:
    """Copy a run's ``model.json``, ``best_value.pt``, ``meta.json`` and ``config.json`` to
    ``dest`` (the transitions in ``data.npz`` stay behind)."""
    return export_files(run, dest, ("model.json", "best_value.pt", "meta.json", "config.json"),
                        "agents.fvi")


def hold_window(env_id: str = "LCEBalloonJumpCycle-v0", scales: Sequence[float] = (1e-3, 3e-3, 1e-2),
                n: int = 32, seed: int = 5) -> dict[float, dict[str, float]]:
    """Success rates of one-step lookahead on the reward alone (``V = 0``) and of the section
    LQR, started at the orbit perturbed by ``scale * (1, 1, 0.3, 0.15) * N(0, 1)``."""
    import torch

    from lce_jump_env.control.controllers import Batch, SectionOGY

    model = {**lookahead.lqr_cost(env_id), "gamma": 0.95, "n_candidates": 21, "hidden": 1}
    zero = torch.nn.Sequential(torch.nn.Linear(5, 1))
    torch.nn.init.zeros_(zero[0].weight)
    torch.nn.init.zeros_(zero[0].bias)
    sm = section_model(env_id)
    out: dict[float, dict[str, float]] = {}
    rng = np.random.default_rng(seed)
    for s in scales:
        X = np.asarray(model["x_star"]) + s * rng.standard_normal((n, 4)) * [1.0, 1.0, 0.3, 0.15]
        st = np.column_stack([np.maximum(X[:, 0], 0.0), X[:, 1], X[:, 2], np.zeros(n), X[:, 3]])
        row = {}
        for name, ctrl in (("lookahead", lookahead.FVIController(zero, model)),
                           ("lqr", Batch(lambda: SectionOGY(sm, window=1.0), n))):
            row[name] = _rollout_from(env_id, ctrl, st, seed)
        out[float(s)] = row
    return out


def _rollout_from(env_id: str, ctrl: Any, states: np.ndarray, seed: int,
                  env_kwargs: dict | None = None) -> float:
    import gymnasium as gym

    from lce_jump_env.control.controllers import row_info

    n = len(states)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        **(env_kwargs or {}))
    obs, info = venv.reset(seed=seed, options={"state": states, "warmup": 0.0})
    if hasattr(ctrl, "attach"):
        ctrl.attach(venv)
    ctrl.reset(list(range(n)))
    infos = [row_info(info, i) for i in range(n)]
    succ, alive = np.zeros(n, bool), np.ones(n, bool)
    for _ in range(int(gym.spec(env_id).max_episode_steps)):
        a = np.clip(ctrl.act_batch(obs, infos), -1, 1).reshape(n, -1)
        obs, r, term, trunc, info = venv.step(a.astype(np.float32))
        infos = [row_info(info, i) for i in range(n)]
        for i in np.flatnonzero(alive):
            if "is_success" in infos[i]:
                succ[i] = bool(infos[i]["is_success"])
        alive &= ~(term | trunc)
        if not alive.any():
            break
    venv.close()
    return float(succ.mean())


def speed(model_dir: str | Path = "lce_jump_env/models/fvi_period1_cycle", episodes: int = 4,
          repeats: int = 3, seed: int = 20_000) -> list[tuple[str, float, int]]:
    """Median wall time of ``episodes`` batched episodes of the cycle variant under ``fvi`` and
    under the planner of :mod:`lce_jump_env.control.mpc` (its benchmark setting), after one warm-up each
    (fvi: the median of ``repeats`` runs; mpc, about 30 s a run: one run):
    ``[(name, seconds, simulated beats per decision)]``."""
    from lce_jump_env.control.mpc import PERIODIC_TARGET, expert_for

    env_id = "LCEBalloonJumpCycle-v0"
    makers = {"fvi": lambda: lookahead.FVIController.load(model_dir),
              "mpc": lambda: expert_for(env_id, {}, PERIODIC_TARGET, 128, w_pair=1.0)}
    out = []
    for name, make in makers.items():
        rollout(env_id, make(), seed, 1)  # compile and load
        ts = []
        for _ in range(repeats if name == "fvi" else 1):
            ctrl = make()
            t = time.perf_counter()
            rollout(env_id, ctrl, seed, episodes)
            ts.append(time.perf_counter() - t)
        beats = (ctrl.cands.size if name == "fvi"
                 else ctrl.cfg.n_candidates * ctrl.cfg.iters * ctrl.cfg.length)
        out.append((name, float(np.median(ts)), int(beats)))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.fvi", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="runs/fvi_period1_cycle", help="run folder")
    ap.add_argument("--config", help="a YAML file of FVIConfig settings (flat, or the RL Zoo "
                                     "layout), e.g. configs/fvi_period2_cycle.yaml")
    ap.add_argument("--env", default=None, help="env id (default LCEBalloonJumpCycle-v0, or the run's)")
    ap.add_argument("--rounds", type=int, default=None,
                    help=f"rounds in all (default: the config's, the run's or {FVIConfig.rounds})")
    ap.add_argument("--seed", type=int, default=None, help="training seed (default 0, or the run's)")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="other FVIConfig settings, e.g. --set gamma=0.9 n_near=4000")
    ap.add_argument("--hold-window", action="store_true",
                    help="only measure how far from the orbit lookahead and LQR still hold it")
    ap.add_argument("--export", metavar="DIR",
                    help="copy the run's best round (what the controller needs, a few hundred kB) "
                         "to DIR, e.g. lce_jump_env/models/fvi_period1_cycle, and exit")
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads of the fits (default 1: the same weights to the last bit "
                         "as 2, and on a loaded machine half the time; python -m agents.train_cost)")
    ap.add_argument("--speed", metavar="MODEL_DIR", nargs="?", const="lce_jump_env/models/fvi_period1_cycle",
                    help="only time 4 episodes under the fvi value of MODEL_DIR against the planner")
    args = ap.parse_args(argv)
    if args.speed:
        try:
            rows = speed(args.speed)
        except FileNotFoundError as e:
            ap.error(str(e))
        base = dict((n, t) for n, t, _ in rows)["mpc"]
        print("| controller | 4 episodes, s (fvi: median of 3; mpc: 1 run) | simulated beats per "
              "decision | x faster than mpc |")
        print("|---|---|---|---|")
        for n, t, b in rows:
            print(f"| {n} | {t:.2f} | {b} | {base / t:.0f} |")
        return 0
    if args.export:
        try:
            export(args.out, args.export)
        except FileNotFoundError as e:
            ap.error(str(e))
        print(f"exported {args.out} to {args.export}")
        return 0
    if args.hold_window:
        res = hold_window(args.env)
        print("| start deviation | one-step lookahead (V = 0) | section LQR |\n|---|---|---|")
        for s, row in res.items():
            print(f"| {s:g} | {100 * row['lookahead']:.0f} % | {100 * row['lqr']:.0f} % |")
        return 0
    kw: dict[str, Any] = {}
    for item in args.set:
        if "=" not in item:
            ap.error(f"--set expects KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        kw[k] = json.loads(v) if v.strip()[:1] in "-0123456789.tf[{" else v
    stored = Path(args.out) / "config.json"
    rounds = {} if args.rounds is None else {"rounds": args.rounds}
    try:
        given = {**load_settings_file(args.config, "FVIConfig"),
                 **{k: v for k, v in (("env_id", args.env), ("seed", args.seed)) if v is not None}}
        if stored.is_file():  # a rerun continues with the run's own settings
            cfg = FVIConfig.from_dict({**json.loads(stored.read_text()), **given, **kw, **rounds})
        else:
            cfg = FVIConfig.from_dict({**given, **kw, **rounds})
    except (TypeError, ValueError, FileNotFoundError) as e:
        ap.error(str(e))
    import torch

    if args.threads < 1:
        ap.error(f"--threads must be at least 1, got {args.threads}")
    torch.set_num_threads(args.threads)
    cmd = command_line("agents.fvi", argv)
    try:
        meta = train(cfg, args.out, command=cmd)
    except ValueError as e:
        ap.error(str(e))
    for r in meta["rounds"]:
        print(f"round {r['round']}: {r['states']} states, eval success {100 * r['eval_success']:.0f} %"
              f" (return {r['eval_return']}), {r['wall_seconds']:.0f} s")
    print(f"{meta['status']}; best eval success {100 * meta['best_eval_success']:.0f} %; "
          f"{meta['wall_seconds_total'] / 60:.1f} min in rounds; {args.out}")
    return 0 if meta["status"] == "finished" else 130


if __name__ == "__main__":
    sys.exit(main())
