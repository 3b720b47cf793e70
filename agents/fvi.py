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
  one-decision-per-cycle env (``decision='cycle'``) acts; ``x' = F(x, a)`` is one beat;
- the reward is ``exp(-q(x')/rho)``, ``q`` the LQR cost-to-go of the deviation from the orbit
  and ``rho`` the ``q`` at which the LQR's action reaches the band's edge;
- ``V`` (an MLP of the scaled deviation and ``log q``) is fitted to
  ``max_a [r(F(x, a)) + gamma V(F(x, a))]`` over ``n_candidates`` actions, on states of the
  attractor under random light, near the orbit, and (each later round) those the current
  policy visits with ``explore_eps`` random actions (the data grow as in DAgger);
- the policy is one-step lookahead: simulate the ``n_candidates`` actions for one beat on
  copies of the env's core (21 beats per decision; the MPC of :mod:`agents.mpc` simulates
  about 4,600) and take the best ``r + gamma V``.

Each round is evaluated on seeds ``eval_seed ..`` (not the benchmark's); the best round's value
net is ``best_value.pt``. The run folder keeps ``config.json``, ``meta.json`` (rounds, their
evaluations, the wall time, the command, the package version and commit), ``value.pt``,
``best_value.pt``, ``model.json`` (what the controller needs besides the net) and ``data.npz``
(the transitions, for resuming; not needed to act). A rerun of the same command continues after
the last finished round; Ctrl-C keeps every finished round.
"""

from __future__ import annotations

import argparse
import json
import platform
import shlex
import sys
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Sequence

import numpy as np

import lce_jump_env

from .controllers import _SEC, rollout, section_model

__all__ = ["FVIConfig", "FVIController", "train", "export", "hold_window", "lqr_cost"]


@dataclass(frozen=True)
class FVIConfig:
    """Settings of :func:`train` (see the module docstring)."""

    env_id: str = "LCEBalloonJumpCycle-v0"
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
        if not isinstance(self.env_id, str):
            raise TypeError(f"FVIConfig.env_id must be an env id string, got {self.env_id!r}")
        for name in ("gamma", "lr", "explore_eps", "p_zero"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise TypeError(f"FVIConfig.{name} must be a number, got {v!r}")
        for name in ("n_candidates", "rounds", "iters_first", "iters", "epochs", "batch_size",
                     "hidden", "n_random_envs", "n_policy_envs", "eval_episodes"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"FVIConfig.{name} must be a positive integer, got {v!r}")
        if self.n_candidates < 2:
            raise ValueError(f"FVIConfig.n_candidates must be >= 2, got {self.n_candidates}")
        if isinstance(self.n_near, bool) or not isinstance(self.n_near, (int, np.integer)) \
                or self.n_near < 0:
            raise ValueError(f"FVIConfig.n_near must be a non-negative integer, got {self.n_near!r}")
        for name in ("seed", "eval_seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"FVIConfig.{name} must be a non-negative integer, got {v!r}")
        if not 0 < self.gamma < 1:
            raise ValueError(f"FVIConfig.gamma must lie in (0, 1), got {self.gamma!r}")
        if not (np.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"FVIConfig.lr must be a positive number, got {self.lr!r}")
        for name in ("explore_eps", "p_zero"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"FVIConfig.{name} must lie in [0, 1], got {getattr(self, name)!r}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "FVIConfig":
        known = {f.name for f in fields(cls)}
        bad = sorted(set(d) - known)
        if bad:
            raise ValueError(f"unknown FVIConfig keys {bad}; valid: {sorted(known)}")
        return cls(**d)


# ----------------------------------------------------------------------------------------------
# the orbit, the reward and the one-beat model
# ----------------------------------------------------------------------------------------------
def lqr_cost(env_id: str) -> dict[str, Any]:
    """The orbit ``x*``, the LQR cost-to-go matrix ``P`` (``Q = I``, ``R = 1e-4``) and ``rho``,
    the ``q = d P d`` at which ``|K d| = 1`` first happens (the band's edge)."""
    mdl = section_model(env_id)
    A, B = mdl.A, mdl.B
    P = np.eye(4)
    for _ in range(2000):
        Kg = np.linalg.solve(1e-4 + B.T @ P @ B, B.T @ P @ A)
        P = np.eye(4) + A.T @ P @ (A - B @ Kg)
    K = mdl.K
    rho = 1.0 / float(K @ np.linalg.solve(P, K))
    return {"x_star": mdl.x_star.tolist(), "P": P.tolist(), "rho": rho, "K": K.tolist(),
            "section_residual": mdl.residual}


class _Reward:
    def __init__(self, model: dict[str, Any]):
        self.xs = np.asarray(model["x_star"], float)
        self.P = np.asarray(model["P"], float)
        self.rho = float(model["rho"])
        self.scale = np.asarray(model["scale"], float) if "scale" in model else np.ones(4)

    def q(self, X: np.ndarray) -> np.ndarray:
        d = X - self.xs
        return np.einsum("...i,ij,...j->...", d, self.P, d) / self.rho

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return np.exp(-self.q(X))

    def features(self, X: np.ndarray) -> np.ndarray:
        z = (X - self.xs) / self.scale
        lq = np.log(self.q(X) + 1e-6)[..., None] / 5.0
        return np.concatenate([z, lq], axis=-1).astype(np.float32)


def _core(venv: Any):
    from lce_jump_env.env import BatchCore

    core = getattr(getattr(venv, "unwrapped", venv), "core", None)
    if not isinstance(core, BatchCore):
        raise TypeError("needs an LCEBalloonJump env (gym.make) or its vector env (gym.make_vec(..., "
                        "vectorization_mode='vector_entry_point'))")
    return core


def _check_cycle_env(core: Any, env_id: str) -> None:
    from lce_jump_env import physics as ph

    if core.settings.icfg[ph.I_DECISION] != ph.DEC_CYCLE:
        raise ValueError(f"{env_id}: fitted value iteration needs decision='cycle' (one decision "
                         "per maximum of r, e.g. LCEBalloonJumpCycle-v0)")
    if core.settings.act_dim != 1:
        raise ValueError(f"{env_id}: one action dimension needed, this env has "
                         f"{core.settings.act_dim}")


def _snapshot(core: Any, rows: np.ndarray | None = None) -> dict[str, np.ndarray]:
    from .mpc import _STATE_ARRAYS

    rows = np.arange(core.n) if rows is None else rows
    return {k: getattr(core, k)[rows].copy() for k in _STATE_ARRAYS}


class OneBeat:
    """Next section states ``F(x, a)`` of many env snapshots for each candidate action, on
    copies of the env's core (float32 actions, as the env receives them)."""

    def __init__(self, settings: Any, cands: np.ndarray, rows: int = 256):
        from lce_jump_env.env import BatchCore

        self.cands = np.asarray(cands, np.float32)
        self.per = max(1, rows)
        self.sim = BatchCore(self.per * self.cands.size, settings, parallel=True)

    def __call__(self, snap: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        from lce_jump_env import physics as K

        from .mpc import _STATE_ARRAYS

        C, sim = self.cands.size, self.sim
        n = len(snap["S"])
        out, ok = np.empty((n, C, 4)), np.empty((n, C), bool)
        for i0 in range(0, n, self.per):
            rows = np.arange(i0, min(n, i0 + self.per))
            m = rows.size * C
            src = np.repeat(rows, C)
            for k in _STATE_ARRAYS:
                getattr(sim, k)[:m] = snap[k][src]
            sim.JOB[:] = K.SKIP
            sim.JOB[:m] = K.STEP
            sim.A[:m, 0] = np.tile(self.cands, rows.size)
            sim.run()
            out[rows] = sim.S[:m][:, _SEC].reshape(rows.size, C, 4)
            ok[rows] = (sim.DIAG[:m, K.D_STATUS] == K.OK).reshape(rows.size, C)
        return out, ok


def _value_net(hidden: int):
    import torch

    return torch.nn.Sequential(torch.nn.Linear(5, hidden), torch.nn.SiLU(),
                               torch.nn.Linear(hidden, hidden), torch.nn.SiLU(),
                               torch.nn.Linear(hidden, hidden), torch.nn.SiLU(),
                               torch.nn.Linear(hidden, 1))


def _predict(net: Any, rew: _Reward, X: np.ndarray) -> np.ndarray:
    import torch

    F = torch.from_numpy(rew.features(X.reshape(-1, 4)))
    with torch.no_grad():
        v = np.concatenate([net(F[i:i + 200_000]).squeeze(-1).numpy()
                            for i in range(0, len(F), 200_000)]) if len(F) else np.zeros(0)
    return v.reshape(X.shape[:-1])


# ----------------------------------------------------------------------------------------------
# the controller
# ----------------------------------------------------------------------------------------------
class FVIController:
    """One-step lookahead with a learned value (batch controller for
    :func:`agents.controllers.rollout`): at each decision the candidate actions are simulated
    for one beat on copies of the env's core and the best ``r + gamma V`` is taken."""

    def __init__(self, net: Any, model: dict[str, Any], explore_eps: float = 0.0, seed: int = 0):
        self.net, self.model = net, model
        self.rew = _Reward(model)
        self.gamma = float(model["gamma"])
        self.cands = np.linspace(-1, 1, int(model["n_candidates"])).astype(np.float32)
        self.explore_eps = float(explore_eps)
        self.rng = np.random.default_rng([seed, 17])
        self.core = self.beat = None
        self._layers = None

    def value(self, X: np.ndarray) -> np.ndarray:
        """The learned value of section states ``X`` (..., 4), row by row in float64
        (:func:`agents.policies.mlp_forward`): a decision does not depend on the batch."""
        from .policies import mlp_forward, torch_layers

        if self._layers is None:
            self._layers = torch_layers(self.net)
        F = self.rew.features(X.reshape(-1, 4))
        return mlp_forward(F, self._layers).reshape(X.shape[:-1])

    @classmethod
    def load(cls, folder: str | Path, best: bool = True) -> "FVIController":
        """The controller of a run or model folder (``model.json`` + ``best_value.pt``)."""
        import torch

        d = Path(folder)
        mj = d / "model.json"
        if not mj.is_file():
            raise FileNotFoundError(f"{mj} is missing: not an agents.fvi run folder (train one "
                                    f"with python -m agents.fvi --out {d})")
        model = json.loads(mj.read_text())
        wf = d / ("best_value.pt" if best and (d / "best_value.pt").is_file() else "value.pt")
        if not wf.is_file():
            raise FileNotFoundError(f"{wf} is missing: the run has no finished round")
        net = _value_net(int(model["hidden"]))
        net.load_state_dict(torch.load(wf, weights_only=True))
        net.eval()
        return cls(net, model)

    def attach(self, venv: Any) -> None:
        self.core = _core(venv)
        _check_cycle_env(self.core, self.model.get("env_id", "env"))
        self.beat = OneBeat(self.core.settings, self.cands, rows=self.core.n)
        self.phi_hat = None if self.core.settings.observe_phi else np.full(self.core.n, 0.15)

    def reset(self, seeds: Sequence[int]) -> None:
        if getattr(self, "phi_hat", None) is not None:
            self.phi_hat[:] = 0.15

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        if self.core is None:
            raise RuntimeError("FVIController.attach(venv) must be called before act_batch")
        # the sensed state (noise, nominal model); without phi, the model's own prediction
        Xn, ok = self.beat(self.core.snapshot(sensed=True, phi=self.phi_hat))
        Q = self.rew(Xn) + self.gamma * self.value(Xn)
        Q[~ok] = -np.inf
        best = np.argmax(Q, axis=1)
        a = self.cands[best].astype(float)
        if self.explore_eps:
            r = self.rng.random(a.size) < self.explore_eps
            a[r] = self.rng.uniform(-1, 1, int(r.sum()))
        if self.phi_hat is not None:  # phi at the next section, as the model predicts it
            k = np.abs(self.cands[None, :] - a[:, None]).argmin(1)
            nxt = Xn[np.arange(a.size), k, 3]
            self.phi_hat = np.where(ok[np.arange(a.size), k] & np.isfinite(nxt), nxt, 0.15)
        return a[:, None]


# ----------------------------------------------------------------------------------------------
# training
# ----------------------------------------------------------------------------------------------
def _collect(env_id: str, n: int, seed: int, ctrl: Any = None, p_zero: float = 0.3
             ) -> dict[str, np.ndarray]:
    """Snapshots of every decision of one episode on each of ``n`` envs: random light
    (``U(-1, 1)``, nominal with probability ``p_zero``) or ``ctrl``'s actions."""
    import gymnasium as gym

    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    venv.reset(seed=seed)
    core = _core(venv)
    if ctrl is not None:
        ctrl.attach(venv)
    rng = np.random.default_rng([seed, 5])
    snaps = []
    for _ in range(int(gym.spec(env_id).max_episode_steps)):
        snaps.append(_snapshot(core))
        if ctrl is None:
            a = rng.uniform(-1, 1, (n, 1))
            a[rng.random(n) < p_zero] = 0.0
        else:
            a = ctrl.act_batch(None)
        venv.step(a.astype(np.float32))
    venv.close()
    return {k: np.concatenate([s[k] for s in snaps]) for k in snaps[0]}


def _near_orbit(env_id: str, xs: np.ndarray, n: int, seed: int) -> dict[str, np.ndarray]:
    """Snapshots of ``n`` section states near the orbit (deviations 1e-3 .. 1e-1)."""
    import gymnasium as gym

    rng = np.random.default_rng([seed, 3])
    sc = rng.choice([1e-3, 3e-3, 1e-2, 3e-2, 1e-1], n)[:, None] * np.array([1.0, 1.0, 0.3, 0.15])
    X = xs + sc * rng.standard_normal((n, 4))
    st = np.column_stack([np.maximum(X[:, 0], 0.0), X[:, 1], X[:, 2], np.zeros(n), X[:, 3]])
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    venv.reset(seed=seed, options={"state": st, "warmup": 0.0})
    snap = _snapshot(_core(venv))
    venv.close()
    return snap


def _fit(net: Any, rew: _Reward, X: np.ndarray, Xn: np.ndarray, ok: np.ndarray,
         cfg: FVIConfig, iters: int, gen: Any) -> float:
    import torch

    R = rew(Xn)
    vmax = 1.0 / (1.0 - cfg.gamma)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    F = torch.from_numpy(rew.features(X))
    loss = torch.tensor(0.0)
    for _ in range(iters):
        Q = np.where(ok, R + cfg.gamma * _predict(net, rew, Xn), -1.0)
        y = torch.from_numpy(np.clip(Q.max(axis=1), 0.0, vmax).astype(np.float32))
        for _ in range(cfg.epochs):
            perm = torch.randperm(len(F), generator=gen)
            for b in range(0, len(F), cfg.batch_size):
                idx = perm[b:b + cfg.batch_size]
                loss = ((net(F[idx]).squeeze(-1) - y[idx]) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
    return float(loss.item())


def _success(env_id: str, ctrl: Any, seed: int, n: int) -> tuple[float, float]:
    eps = rollout(env_id, ctrl, seed, n)
    return float(np.mean([bool(e.success) for e in eps])), float(np.mean([e.ret for e in eps]))


def train(cfg: FVIConfig, out: str | Path, progress: bool = True,
          command: str | None = None) -> dict[str, Any]:
    """Run (or continue) fitted value iteration into ``out``; returns ``meta``."""
    import gymnasium as gym
    import torch
    from tqdm import tqdm

    from .train import git_commit

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cpath, mpath = out / "config.json", out / "meta.json"
    if cpath.is_file():
        old = FVIConfig.from_dict(json.loads(cpath.read_text()))
        if {k: v for k, v in asdict(old).items() if k != "rounds"} != \
                {k: v for k, v in asdict(cfg).items() if k != "rounds"}:
            raise ValueError(f"{out} holds a run with other settings ({cpath}); use another "
                             "--out or the same settings")
    if mpath.is_file() and cfg.rounds <= len(json.loads(mpath.read_text())["rounds"]):
        return json.loads(mpath.read_text())  # nothing to add: leave the run as it is
    cpath.write_text(json.dumps(asdict(cfg), indent=2))
    venv = gym.make_vec(cfg.env_id, num_envs=1, vectorization_mode="vector_entry_point")
    _check_cycle_env(_core(venv), cfg.env_id)
    settings = _core(venv).settings
    venv.close()
    #: wall_seconds_total counts every invocation from start to end (data, fits, evaluations)
    meta: dict[str, Any] = json.loads(mpath.read_text()) if mpath.is_file() else {
        "algo": "fvi", "env_id": cfg.env_id, "rounds": [], "wall_seconds_total": 0.0,
        "package_version": lce_jump_env.__version__, "git_commit": git_commit(),
        "python": platform.python_version(), "torch": torch.__version__}
    meta.setdefault("commands", []).append(command or "agents.fvi.train")
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    cands = np.linspace(-1, 1, cfg.n_candidates).astype(np.float32)
    beat = OneBeat(settings, cands)
    t0, wall0 = time.time(), float(meta["wall_seconds_total"])
    done = len(meta["rounds"])
    mfile, dfile = out / "model.json", out / "data.npz"
    if done:
        model = json.loads(mfile.read_text())
        d = np.load(dfile)
        X, Xn, ok = d["X"], d["Xn"], d["ok"]
        net = _value_net(cfg.hidden)
        net.load_state_dict(torch.load(out / "value.pt", weights_only=True))
    else:
        model = {**lqr_cost(cfg.env_id), "gamma": cfg.gamma, "n_candidates": cfg.n_candidates,
                 "hidden": cfg.hidden, "env_id": cfg.env_id}
        snaps = [_collect(cfg.env_id, cfg.n_random_envs, cfg.seed * 1000 + 1, p_zero=cfg.p_zero)]
        if cfg.n_near:
            snaps.append(_near_orbit(cfg.env_id, np.asarray(model["x_star"]), cfg.n_near,
                                     cfg.seed * 1000 + 2))
        snap = {k: np.concatenate([s[k] for s in snaps]) for k in snaps[0]}
        X = snap["S"][:, _SEC].copy()
        model["scale"] = X.std(axis=0).tolist()
        Xn, ok = beat(snap)
        net = _value_net(cfg.hidden)
    rew = _Reward(model)
    mfile.write_text(json.dumps(model, indent=2))
    best = max((r["eval_success"] for r in meta["rounds"]), default=-1.0)
    bar = tqdm(total=cfg.rounds, initial=min(done, cfg.rounds), desc="fvi rounds",
               disable=not progress)
    status = "finished"
    try:
        for rnd in range(done, cfg.rounds):
            t1 = time.time()
            if rnd > 0:  # states the current policy visits, with exploration
                ctrl = FVIController(net, model, explore_eps=cfg.explore_eps, seed=cfg.seed + rnd)
                snap = _collect(cfg.env_id, cfg.n_policy_envs, cfg.seed * 1000 + 100 + rnd, ctrl)
                Xn2, ok2 = beat(snap)
                X = np.concatenate([X, snap["S"][:, _SEC]])
                Xn, ok = np.concatenate([Xn, Xn2]), np.concatenate([ok, ok2])
            loss = _fit(net, rew, X, Xn, ok, cfg, cfg.iters_first if rnd == 0 else cfg.iters, gen)
            net.eval()
            succ, ret = _success(cfg.env_id, FVIController(net, model), cfg.eval_seed,
                                 cfg.eval_episodes)
            torch.save(net.state_dict(), out / "value.pt")
            if succ >= best:
                best = succ
                torch.save(net.state_dict(), out / "best_value.pt")
            np.savez(dfile, X=X, Xn=Xn, ok=ok)
            meta["rounds"].append({"round": rnd, "states": int(len(X)), "loss": round(loss, 5),
                                   "eval_success": succ, "eval_return": round(ret, 2),
                                   "wall_seconds": round(time.time() - t1, 1)})
            meta["wall_seconds_total"] = round(wall0 + time.time() - t0, 1)
            mpath.write_text(json.dumps(meta, indent=2))
            bar.update()
            bar.set_postfix(eval_success=f"{succ:.2f}", states=len(X))
    except KeyboardInterrupt:
        status = "interrupted"
    finally:
        bar.close()
    meta["status"] = status
    meta["best_eval_success"] = best
    meta["wall_seconds_total"] = round(wall0 + time.time() - t0, 1)
    mpath.write_text(json.dumps(meta, indent=2))
    return meta


def export(run: str | Path, dest: str | Path) -> Path:
    """Copy a run's ``model.json``, ``best_value.pt``, ``meta.json`` and ``config.json`` to
    ``dest`` (the transitions in ``data.npz`` stay behind)."""
    import shutil

    run, dest = Path(run), Path(dest)
    need = ("model.json", "best_value.pt", "meta.json", "config.json")
    missing = [f for f in need if not (run / f).is_file()]
    if missing:
        raise FileNotFoundError(f"{run} lacks {missing}: not a finished agents.fvi run")
    dest.mkdir(parents=True, exist_ok=True)
    for f in need:
        shutil.copy2(run / f, dest / f)
    return dest


def hold_window(env_id: str = "LCEBalloonJumpCycle-v0", scales: Sequence[float] = (1e-3, 3e-3, 1e-2),
                n: int = 32, seed: int = 5) -> dict[float, dict[str, float]]:
    """Success rates of one-step lookahead on the reward alone (``V = 0``) and of the section
    LQR, started at the orbit perturbed by ``scale * (1, 1, 0.3, 0.15) * N(0, 1)``."""
    import torch

    from .controllers import Batch, SectionOGY

    model = {**lqr_cost(env_id), "gamma": 0.95, "n_candidates": 21, "hidden": 1}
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
        for name, ctrl in (("lookahead", FVIController(zero, model)),
                           ("lqr", Batch(lambda: SectionOGY(sm, window=1.0), n))):
            row[name] = _rollout_from(env_id, ctrl, st, seed)
        out[float(s)] = row
    return out


def _rollout_from(env_id: str, ctrl: Any, states: np.ndarray, seed: int) -> float:
    import gymnasium as gym

    from .controllers import row_info

    n = len(states)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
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


def speed(model_dir: str | Path = "agents/models/fvi_period1_cycle", episodes: int = 4,
          repeats: int = 3, seed: int = 20_000) -> list[tuple[str, float, int]]:
    """Median wall time of ``episodes`` batched episodes of the cycle variant under ``fvi`` and
    under the planner of :mod:`agents.mpc` (its benchmark setting), after one warm-up each
    (fvi: the median of ``repeats`` runs; mpc, about 30 s a run: one run):
    ``[(name, seconds, simulated beats per decision)]``."""
    from .imitate import expert_for
    from .mpc import PERIODIC_TARGET

    env_id = "LCEBalloonJumpCycle-v0"
    makers = {"fvi": lambda: FVIController.load(model_dir),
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
    ap.add_argument("--env", default=None, help="env id (default LCEBalloonJumpCycle-v0, or the run's)")
    ap.add_argument("--rounds", type=int, default=FVIConfig.rounds)
    ap.add_argument("--seed", type=int, default=None, help="training seed (default 0, or the run's)")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="other FVIConfig settings, e.g. --set gamma=0.9 n_near=4000")
    ap.add_argument("--hold-window", action="store_true",
                    help="only measure how far from the orbit lookahead and LQR still hold it")
    ap.add_argument("--export", metavar="DIR",
                    help="copy the run's best round (what the controller needs, a few hundred kB) "
                         "to DIR, e.g. agents/models/fvi_period1_cycle, and exit")
    ap.add_argument("--speed", metavar="MODEL_DIR", nargs="?", const="agents/models/fvi_period1_cycle",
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
        kw[k] = json.loads(v) if v.strip()[:1] in "-0123456789.tf[" else v
    stored = Path(args.out) / "config.json"
    try:
        given = {k: v for k, v in (("env_id", args.env), ("seed", args.seed)) if v is not None}
        if stored.is_file():  # a rerun continues with the run's own settings
            cfg = FVIConfig.from_dict({**json.loads(stored.read_text()), **given, **kw,
                                       "rounds": args.rounds})
        else:
            cfg = FVIConfig.from_dict({**given, **kw, "rounds": args.rounds})
    except (TypeError, ValueError) as e:
        ap.error(str(e))
    import torch

    torch.set_num_threads(max(1, min(2, torch.get_num_threads())))
    cmd = "python -m agents.fvi " + " ".join(shlex.quote(a) for a in (argv if argv is not None
                                                                       else sys.argv[1:]))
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
