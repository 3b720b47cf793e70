"""Fitted Q iteration on exact one-beat transitions: a policy that acts from the observation.

    python -m agents.fqi --config configs/fqi_height_cycle.yaml --out runs/fqi_height_cycle
    python -m agents.fqi --out DIR --rounds N        # continues a run after its last round
    python -m agents.fqi --export DIR lce_jump_env/models/fqi_height_cycle

Why: on the height task the tree planner (:mod:`lce_jump_env.control.tree`) jumps far higher than the
best constant by searching bang-bang sequences on the simulator, while PPO plateaus at about
+10 %: the best action is a discontinuous function of the state, which a Gaussian or
categorical policy fitted by policy gradients averages away. Here the simulator is used only
for training, as a generative model (Ernst et al. 2005, tree-based batch mode RL; Riedmiller
2005, neural fitted Q iteration):

- the state is the section state ``x = (y, ydot, r, phi)`` at a maximum of ``r``, where the
  one-decision-per-cycle env acts (``decision='cycle'``), or ``x = (y, r, rdot, phi)`` at an
  apex of a jump (``decision='apex'``: ``configs/fqi_height_apex.yaml``), and it is in the
  observation;
- for every sampled state, each action level is simulated for one beat on copies of the env's
  batch (:func:`lce_jump_env.control.qpolicy.beat_transitions`): the next state and the env's reward;
- ``Q(x, a)`` (an MLP with one output per level) is fitted to
  ``r(x, a) + gamma max_a' Q(x', a')`` (``fail_value`` where the simulation failed), on states
  of the attractor under random light and (each later round) those the current greedy policy
  visits with ``explore_eps`` random levels (the data grow as in DAgger);
- the policy is ``argmax_a Q(x, a)`` of the observation (:class:`lce_jump_env.control.qpolicy.QPolicy`):
  no simulator at run time.

Over a family of plants (``plant_jitter``, ``configs/fqi_height_apex_family.yaml``): the envs
whose states are sampled are plants drawn off the model as the env draws them (``param_jitter``:
every parameter times ``1 + plant_jitter U(-1, 1)``, only plants that beat), and each state's
beats are simulated on its own plant (the snapshot carries the plant's parameters), so that Q is
the expected return over the family (domain randomisation); the policy still reads only the
observation, and its env is the model's. ``eval_jitters`` scores a round by the mean of the
primary metric over those ``param_jitter`` values (0: the nominal plant), the same seeds for each.

Each round is evaluated on seeds ``eval_seed ..`` (not the benchmark's) by the task's primary
metric (the mean apex height on the height task, the success rate on the periodic tasks, the
mean return otherwise); the best round's
net is ``best_q.pt``. The run folder keeps ``config.json``, ``meta.json`` (rounds, evaluations,
wall time, commands, package version and commit), ``q.pt``, ``best_q.pt``, ``model.json`` (what
the policy needs besides the net), ``data.npz`` (the transitions, for resuming; not needed
to act) and ``rng.pt`` (the minibatch generator's state, so that a resumed run is bit-identical
to an uninterrupted one). A rerun of the same command continues after the last finished round;
Ctrl-C keeps every finished round.
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lce_jump_env.control.lookahead import plant_for_fvi
from lce_jump_env.control.policies import QPolicy
from lce_jump_env.control.qpolicy import beat_transitions, q_net, section_features
from lce_jump_env.params import check_levels, check_number
from lce_jump_env.plant import section_columns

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

__all__ = ["FQIConfig", "load_config", "train", "export"]


@dataclass(frozen=True)
class FQIConfig:
    """Settings of :func:`train` (see the module docstring)."""

    env_id: str = "LCEBalloonJumpCycle-v0"
    #: the env's options in training; the reward is the env's (here: each apex pays h - 5)
    env_kwargs: dict = field(default_factory=lambda: {
        "task": "height", "task_kwargs": {"w_light": 0.0, "offset": 5.0}})
    levels: tuple[float, ...] = (-1.0, 1.0)
    gamma: float = 0.95
    fail_value: float = -10.0
    rounds: int = 6
    iters_first: int = 40
    iters: int = 20
    epochs: int = 2
    batch_size: int = 2048
    lr: float = 1e-3
    hidden: int = 256
    n_random_envs: int = 2048
    n_policy_envs: int = 1024
    explore_eps: float = 0.2
    eval_episodes: int = 64
    eval_seed: int = 50_000
    seed: int = 0
    #: training over the family (domain randomisation): the envs whose states are sampled, and
    #: so the beats simulated from them, are plants drawn with ``param_jitter = plant_jitter``
    #: (only plants that beat, as the env draws them); the policy's own env stays the model
    plant_jitter: float = 0.0
    #: a round's score is the mean of the primary metric on the evaluation seeds over these
    #: ``param_jitter`` values (0: the nominal plant), the same seeds for each
    eval_jitters: tuple[float, ...] = (0.0,)

    def __post_init__(self) -> None:
        check_fitting_settings(self)
        if not isinstance(self.env_kwargs, dict):
            raise TypeError(f"FQIConfig.env_kwargs must be a dict of env options, got "
                            f"{self.env_kwargs!r}")
        check_levels("FQIConfig.levels", self.levels)
        check_number("FQIConfig.fail_value", self.fail_value)
        _check_jitter("FQIConfig.plant_jitter", self.plant_jitter)
        if self.plant_jitter > 0 and "param_jitter" in self.env_kwargs:
            raise ValueError("FQIConfig: give the training plants' jitter once, as plant_jitter "
                             "(env_kwargs['param_jitter'] would also become the policy's env)")
        if isinstance(self.eval_jitters, list):
            object.__setattr__(self, "eval_jitters", tuple(self.eval_jitters))
        if not isinstance(self.eval_jitters, tuple) or not self.eval_jitters:
            raise ValueError(f"FQIConfig.eval_jitters must be a non-empty list of param_jitter "
                             f"values, got {self.eval_jitters!r}")
        for j in self.eval_jitters:
            _check_jitter("FQIConfig.eval_jitters", j)
        if len(set(self.eval_jitters)) != len(self.eval_jitters):
            raise ValueError(f"FQIConfig.eval_jitters repeats a value: {self.eval_jitters!r}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "FQIConfig":
        return settings_from_dict(cls, d)


def _check_jitter(name: str, value: Any) -> None:
    """A ``param_jitter`` value: a relative half-width in [0, 0.5) (as the env takes it)."""
    if check_number(name, value, low=0.0) >= 0.5:
        raise ValueError(f"{name} is a relative half-width of every parameter (0.05 = +-5 %); "
                         f"it must be < 0.5, got {value!r}")


def _train_kwargs(cfg: FQIConfig) -> dict[str, Any]:
    """The env options of the envs whose states are sampled: ``env_kwargs`` with the family's
    ``param_jitter`` (the snapshots carry each env's plant into the simulated beats)."""
    if cfg.plant_jitter > 0:
        return {**cfg.env_kwargs, "param_jitter": float(cfg.plant_jitter)}
    return cfg.env_kwargs


def _eval_kwargs(cfg: FQIConfig) -> dict[str, Any]:
    """The env options a policy is evaluated on: the training options without the reward's
    training-only settings (as the benchmark evaluates it)."""
    from .lib.registry import evaluation_kwargs

    return evaluation_kwargs(cfg.env_kwargs)


# ----------------------------------------------------------------------------------------------
# data
# ----------------------------------------------------------------------------------------------
class _Greedy:
    """The greedy policy of a torch Q net, with ``eps`` random levels (for collecting)."""

    def __init__(self, net: Any, levels: np.ndarray, eps: float, seed: int, cols: list[int]):
        self.net, self.levels, self.eps, self.cols = net, levels, eps, cols
        self.rng = np.random.default_rng([seed, 23])

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            q = self.net(torch.from_numpy(np.ascontiguousarray(obs[:, self.cols]))).numpy()
        k = np.argmax(q, axis=1)
        r = self.rng.random(k.size) < self.eps
        k[r] = self.rng.integers(0, self.levels.size, int(r.sum()))
        return self.levels[k]


def _collect(cfg: FQIConfig, n: int, seed: int, act: Any = None) -> dict[str, np.ndarray]:
    """Section states of every decision of one episode on each of ``n`` envs, and every level's
    beat from each. ``act(obs)`` gives the actions; without it, a third of the envs draws
    ``U(-1, 1)``, a third random levels, a third holds a random level and switches it with
    probability 0.3 per beat."""
    import gymnasium as gym

    venv = gym.make_vec(cfg.env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        **_train_kwargs(cfg))
    obs, _ = venv.reset(seed=seed)
    core = plant_for_fvi(venv)
    levels = np.asarray(cfg.levels, np.float32).astype(np.float64)
    rng = np.random.default_rng([seed, 5])
    mode = rng.integers(0, 3, n)
    held = rng.choice(levels, n)
    snaps = []
    for _ in range(int(gym.spec(cfg.env_id).max_episode_steps)):
        snaps.append(core.snapshot())
        if act is None:
            flip = rng.random(n) < 0.3
            held = np.where(flip, rng.choice(levels, n), held)
            a = np.where(mode == 0, rng.uniform(-1, 1, n),
                         np.where(mode == 1, rng.choice(levels, n), held))
        else:
            a = act(obs)
        obs, *_ = venv.step(a[:, None].astype(np.float32))
    snap = {k: np.concatenate([s[k] for s in snaps]) for k in snaps[0]}
    out = beat_transitions(snap, core.config, levels)
    cols = section_columns(core.config.decision, "agents.fqi")
    venv.close()
    return {"X": snap["S"][:, cols].copy(), "Xn": out["Xn"], "ok": out["ok"],
            "R": out["reward"]}


# ----------------------------------------------------------------------------------------------
# fitting and evaluation
# ----------------------------------------------------------------------------------------------
def _fit(net: Any, data: dict[str, np.ndarray], cfg: FQIConfig, iters: int, gen: Any,
         cols: list[int]) -> float:
    """``iters`` fitted-Q iterations: each sets the targets ``r + gamma max Q(x')`` with the
    current net and fits ``epochs`` passes to them."""
    import torch

    ok = data["ok"] & np.isfinite(data["Xn"]).all(-1)
    F = torch.from_numpy(section_features(data["X"], cols))
    Fn = torch.from_numpy(section_features(np.nan_to_num(data["Xn"]), cols).reshape(-1, 4))
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    loss = torch.tensor(0.0)
    L = len(cfg.levels)
    for _ in range(iters):
        with torch.no_grad():
            qn = torch.cat([net(Fn[i:i + 200_000]) for i in range(0, len(Fn), 200_000)])
        vn = qn.max(dim=1).values.numpy().reshape(-1, L)
        y = torch.from_numpy(np.where(ok, data["R"] + cfg.gamma * vn,
                                      cfg.fail_value).astype(np.float32))
        for _ in range(cfg.epochs):
            perm = torch.randperm(len(F), generator=gen)
            for b in range(0, len(F), cfg.batch_size):
                idx = perm[b:b + cfg.batch_size]
                loss = ((net(F[idx]) - y[idx]) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
    return float(loss.item())


def _check_env(venv: Any, env_id: str) -> list[int]:
    """The section columns of ``venv``'s decision; a ``ValueError`` unless it decides once per
    maximum of r or per apex, on one action."""
    plant = plant_for_fvi(venv)
    cols = section_columns(plant.config.decision, f"{env_id}: fitted Q iteration")
    if plant.config.act_dim != 1:
        raise ValueError(f"{env_id}: one action dimension needed, this env has "
                         f"{plant.config.act_dim}")
    return cols


def _evaluate(folder: Path, cfg: FQIConfig, weights: str = "q.pt") -> list[float]:
    """The primary metric of the greedy policy saved as ``weights`` in ``folder`` on the
    evaluation seeds, one per ``cfg.eval_jitters`` (plants drawn with that ``param_jitter``):
    the mean apex height on the height task, the success rate on the periodic tasks, the mean
    return otherwise."""
    from .lib.episodes import run_episodes

    pol = QPolicy(folder, weights=weights)
    seeds = list(range(cfg.eval_seed, cfg.eval_seed + cfg.eval_episodes))
    return [_metric(run_episodes(pol, seeds, env_kwargs={"param_jitter": float(j)} if j > 0
                                 else None), cfg) for j in cfg.eval_jitters]


def _metric(outs: list[Any], cfg: FQIConfig) -> float:
    """The primary metric of episodes ``outs`` (see :func:`_evaluate`)."""
    task = cfg.env_kwargs.get("task", "periodic")
    if task == "height":
        return float(np.nanmean([o.apex_mean for o in outs]))
    if task == "periodic":
        return float(np.mean([bool(o.success) for o in outs]))
    return float(np.mean([o.episode_return for o in outs]))


def train(cfg: FQIConfig, out: str | Path, progress: bool = True,
          command: str | None = None) -> dict[str, Any]:
    """Run (or continue) fitted Q iteration into ``out``; returns ``meta``."""
    import gymnasium as gym
    import torch

    out, cpath, mpath, finished = open_run(cfg, out)
    if finished is not None:
        return finished  # nothing to add: leave the run as it is
    venv = gym.make_vec(cfg.env_id, num_envs=1, vectorization_mode="vector_entry_point",
                        **cfg.env_kwargs)
    cols = _check_env(venv, cfg.env_id)
    venv.close()
    write_json(cpath, asdict(cfg))
    meta = run_meta(mpath, "fqi", cfg.env_id, command or "agents.fqi.train",
                    torch=torch.__version__)
    model = {"kind": "fqi", "env_id": cfg.env_id, "env_kwargs": _eval_kwargs(cfg),
             "levels": list(cfg.levels), "hidden": cfg.hidden, "depth": 3, "gamma": cfg.gamma,
             "decision": "apex" if cols == section_columns("apex") else "cycle",
             "section_columns": cols,
             "features": "observation columns " + ("(y, r, rdot, phi)" if cols ==
                                                   section_columns("apex") else "(y, ydot, r, phi)")}
    write_json(out / "model.json", model)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    levels = np.asarray(cfg.levels, np.float32).astype(np.float64)
    net = q_net(cfg.hidden, levels.size)
    dfile = out / "data.npz"
    data: dict[str, np.ndarray] = {}
    if meta["rounds"]:
        data = dict(np.load(dfile))
        net.load_state_dict(torch.load(out / "q.pt", weights_only=True))
        restore_generator(gen, out)  # the minibatch order carries on where the last round left it
    runner = Rounds(meta, mpath, cfg.rounds, desc="fqi rounds", score="eval",
                    best_name="best_eval", progress=progress)

    def one_round(rnd: int) -> tuple[dict[str, Any], dict[str, Any]]:
        nonlocal data
        if rnd == 0:
            data = _collect(cfg, cfg.n_random_envs, cfg.seed * 1000 + 1)
        else:  # states the current greedy policy visits, with exploration
            net.eval()
            new = _collect(cfg, cfg.n_policy_envs, cfg.seed * 1000 + 100 + rnd,
                           _Greedy(net, levels, cfg.explore_eps, cfg.seed + rnd, cols))
            data = {k: np.concatenate([data[k], new[k]]) for k in data}
        net.train()
        loss = _fit(net, data, cfg, cfg.iters_first if rnd == 0 else cfg.iters, gen, cols)
        net.eval()
        save_torch(net.state_dict(), out / "q_round.pt")  # q.pt only holds finished rounds
        scores = _evaluate(out, cfg, "q_round.pt")
        score = float(np.mean(scores))
        os.replace(out / "q_round.pt", out / "q.pt")
        if runner.improves(score):
            save_torch(net.state_dict(), out / "best_q.pt")
        save_npz(dfile, **data)
        save_generator(gen, out)
        row = {"states": int(len(data["X"])), "loss": round(loss, 5), "eval": round(score, 4)}
        if cfg.eval_jitters != (0.0,):  # the score's parts, one per plant family
            row["eval_by_jitter"] = {f"{j:g}": round(v, 4) for j, v in zip(cfg.eval_jitters, scores)}
        return row, {"eval": f"{score:.3f}", "states": len(data["X"])}

    return runner.run(one_round)


def export(run: str | Path, dest: str | Path) -> Path:
    """Copy a run's ``model.json``, ``best_q.pt``, ``meta.json`` and ``config.json`` to
    ``dest`` (the transitions in ``data.npz`` stay behind)."""
    return export_files(run, dest, ("model.json", "best_q.pt", "meta.json", "config.json"),
                        "agents.fqi")


def load_config(path: str | None) -> dict[str, Any]:
    """The FQIConfig settings of a YAML file: a flat mapping, or the RL Zoo layout (one block
    under the env id, which becomes ``env_id``)."""
    return load_settings_file(path, "FQIConfig")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.fqi", description=__doc__.split("\n")[0])
    ap.add_argument("--config", help="a YAML file of FQIConfig settings")
    ap.add_argument("--out", default="runs/fqi_height_cycle", help="the run folder")
    ap.add_argument("--rounds", type=int, help="rounds in all (continues a run)")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--export", nargs=2, metavar=("RUN", "DEST"),
                    help="copy a finished run's model to DEST and exit")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.export:
        print(export(*args.export))
        return 0
    d = load_config(args.config)
    if args.rounds is not None:
        d["rounds"] = args.rounds
    if args.seed is not None:
        d["seed"] = args.seed
    cpath = Path(args.out) / "config.json"
    if not args.config and cpath.is_file():  # continue a run with its own settings
        d = {**json.loads(cpath.read_text()), **d}
    cfg = FQIConfig.from_dict(d)
    cmd = command_line("agents.fqi", argv)
    meta = train(cfg, args.out, progress=not args.no_progress, command=cmd)
    print(json.dumps({"status": meta.get("status"), "best_eval": meta.get("best_eval"),
                      "rounds": len(meta["rounds"]),
                      "wall_minutes": round(meta["wall_seconds_total"] / 60, 1)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
