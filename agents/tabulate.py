"""Tabulate the one-beat map where an fvi controller goes: a policy for period 1 from the chaos.

    python -m agents.tabulate [--value lce_jump_env/models/fvi_period1_cycle] [--out runs/table_period1_cycle]
    python -m agents.tabulate --out DIR --rounds N       # continues a run after its last round
    python -m agents.tabulate --export DIR lce_jump_env/models/table_period1_cycle [--hold-q 3]

Why: the one-step lookahead of :mod:`agents.fvi` reaches period 1 from the chaos on 96 % of the
benchmark's seeds, but it simulates its 21 candidate actions from the env's exact state: a
planner. Learned policies (PPO, SAC, fqi, a distilled Q) stay below 20 %. Here the planner's
simulator is replaced by a table of the beat (:mod:`lce_jump_env.control.beattable`): exact successors and
Jacobians of every candidate at sampled section states, and the local-linear prediction from the
nearest row. The policy looks ahead through the table on the fvi value and acts from the
observation alone (:class:`lce_jump_env.control.policies.TablePolicy`).

The rows are the states that matter, gathered as in DAgger (Ross et al. 2011):

- round 0: the states the fvi controller (with its LQR hand-over, ``fvi_lqr``) visits from the
  chaos on ``n_envs`` envs, seeds ``1000 + seed * 100000 ..``;
- each later round: the states the table policy of the rows so far visits, on fresh seeds
  (``2000 + 300 (round - 1) + seed * 100000 ..``);
- only states outside the LQR's window (``q >= hold_q``) become rows: inside it the LQR acts;
  with ``keep="disagree"`` a later round keeps only the states where the table so far would
  take another candidate than the exact beat (the rows that change a decision).

Each round is evaluated on the success of ``eval_episodes`` episodes from the chaos, seeds
``eval_seed ..`` (not the benchmark's 20000 ..); the best round's rows (all rows up to it) are
the model. The run folder keeps ``config.json``, ``meta.json`` (rounds, evaluations, rows, wall
time, commands, package version and commit), ``model.json`` (the fvi model's, with the table's
settings), ``best_value.pt`` (the fvi value) and one ``rows_NNN.npz`` per round. A rerun of the
same command continues after the last finished round; Ctrl-C or a SIGTERM keeps every
finished round and writes the status.
``--export`` writes ``table.npz`` (the best round's rows) with the rest of the model.
"""

from __future__ import annotations

import argparse
import json
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lce_jump_env.control.beattable import (
    TABLE_FILE,
    BeatTable,
    TableLookahead,
    best_candidate,
    save_rows,
    table_rows,
)
from lce_jump_env.control.folder import read_model_json
from lce_jump_env.params import check_number

from .lib.provenance import command_line, export_files, write_json
from .lib.rounds import Rounds
from .lib.settings import open_run, run_meta, settings_from_dict

__all__ = ["TableConfig", "train", "export"]


@dataclass(frozen=True)
class TableConfig:
    """Settings of :func:`train` (see the module docstring)."""

    #: the fvi model (or run) folder whose value and candidates the policy uses
    value: str = "lce_jump_env/models/fvi_period1_cycle"
    rounds: int = 8
    n_envs: int = 256
    #: the forward-difference step of the Jacobians (in the section state's units)
    eps: float = 1e-5
    #: the LQR acts where the sensed scaled cost-to-go q < hold_q; rows only outside
    hold_q: float = 1.0
    #: which of a later round's states become rows: ``"all"``, or ``"disagree"``: only those
    #: where the table so far takes another candidate than the exact beat would (the rows
    #: that change a decision; a far smaller table)
    keep: str = "all"
    eval_episodes: int = 256
    eval_seed: int = 50_000
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.value, str):
            raise TypeError(f"TableConfig.value must be the path of an fvi model folder, got "
                            f"{self.value!r}")
        for f in ("rounds", "n_envs", "eval_episodes"):
            check_number(f"TableConfig.{f}", getattr(self, f), integer=True, low=1)
        for f in ("eval_seed", "seed"):
            check_number(f"TableConfig.{f}", getattr(self, f), integer=True, low=0)
        check_number("TableConfig.eps", self.eps, low=0, strict=True, high=1e-2)
        check_number("TableConfig.hold_q", self.hold_q, low=0)
        if self.keep not in ("all", "disagree"):
            raise ValueError(f"TableConfig.keep must be 'all' or 'disagree', got {self.keep!r}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "TableConfig":
        return settings_from_dict(cls, d)


def _seeds(cfg: TableConfig, rnd: int) -> int:
    base = 1000 if rnd == 0 else 2000 + 300 * (rnd - 1)
    return base + cfg.seed * 100_000


def _collect(env_id: str, ctrl: Any, n: int, seed: int, hold_q: float, fvi: Any,
             env_kwargs: dict | None = None) -> dict[str, np.ndarray]:
    """The table rows of every decision of one episode on each of ``n`` envs under ``ctrl``,
    outside the LQR's window."""
    import gymnasium as gym

    from lce_jump_env.control.lookahead import plant_for_fvi

    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        **(env_kwargs or {}))
    obs, _ = venv.reset(seed=seed)
    core = plant_for_fvi(venv)
    if hasattr(ctrl, "attach"):
        ctrl.attach(venv)
    ctrl.reset(list(range(seed, seed + n)))
    snaps = []
    for _ in range(int(gym.spec(env_id).max_episode_steps)):
        snaps.append(core.snapshot())
        a = np.clip(ctrl.act_batch(obs, None), -1, 1).reshape(n, -1)
        obs, *_ = venv.step(a.astype(np.float32))
    config = core.config
    venv.close()
    snap = {k: np.concatenate([s[k] for s in snaps]) for k in snaps[0]}
    far = fvi.rew.q(snap["S"][:, fvi.cols]) >= hold_q
    snap = {k: v[far] for k, v in snap.items()}
    return table_rows(snap, config, fvi.cands)


def _rows_file(out: Path, rnd: int) -> Path:
    return out / f"rows_{rnd:03d}.npz"


def _load_rows(out: Path, upto: int) -> list[dict[str, np.ndarray]]:
    parts = []
    for r in range(upto):
        f = _rows_file(out, r)
        if not f.is_file():
            raise FileNotFoundError(f"{f} is missing: the run folder {out} is incomplete")
        with np.load(f) as d:
            parts.append({k: d[k] for k in ("X", "F", "J", "ok")})
    return parts


def _fvi_model(value: str) -> tuple[Any, dict[str, Any], Path]:
    from lce_jump_env.control.lookahead import FVIController

    d = Path(value)
    _, model = read_model_json(d, "agents.fvi")
    if model.get("kind") not in (None, "fvi"):
        raise ValueError(f"{d}: kind {model.get('kind')!r}; --value needs an agents.fvi model")
    wf = d / "best_value.pt"
    if not wf.is_file():
        raise FileNotFoundError(f"{wf} is missing: --value needs a finished agents.fvi model")
    return FVIController.load(d), model, wf


def train(cfg: TableConfig, out: str | Path, progress: bool = True,
          command: str | None = None) -> dict[str, Any]:
    """Run (or continue) the tabulation into ``out``; returns ``meta``."""
    import torch

    from lce_jump_env.control.controllers import rollout
    from lce_jump_env.control.lookahead import FVIController

    out, cpath, mpath, finished = open_run(cfg, out)
    if finished is not None:
        return finished  # nothing to add: leave the run as it is
    fvi0, fmodel, wf = _fvi_model(cfg.value)
    fvi_cols = list(fvi0.cols)
    env_id = fmodel.get("env_id", "LCEBalloonJumpCycle-v0")
    env_kw = fmodel.get("env_kwargs", {})
    if not (out / "best_value.pt").is_file():
        shutil.copy2(wf, out / "best_value.pt")
    model = {**fmodel, "kind": "table", "hold_q": cfg.hold_q, "eps": cfg.eps,
             "value_from": str(cfg.value), "table": TABLE_FILE,
             "features": ("observation columns (y, ydot, r, phi)" if fvi_cols == [0, 1, 2, 4] else
                          "the newest apex height and observation columns (r, rdot, phi)")}
    write_json(out / "model.json", model)
    write_json(cpath, asdict(cfg))
    meta = run_meta(mpath, "tabulate", env_id, command or "agents.tabulate.train",
                    torch=torch.__version__)
    fvi = FVIController.load(out, hold_q=cfg.hold_q)
    parts = _load_rows(out, len(meta["rounds"]))
    scale = np.asarray(meta["scale"]) if meta["rounds"] else None
    runner = Rounds(meta, mpath, cfg.rounds, desc="tabulate rounds", score="eval_success",
                    best_name="best_eval_success", progress=progress)

    def one_round(rnd: int) -> tuple[dict[str, Any], dict[str, Any]]:
        nonlocal parts, scale
        if rnd == 0:  # the planner's states
            teacher = FVIController.load(out, hold_q=cfg.hold_q)
            rows = _collect(env_id, teacher, cfg.n_envs, _seeds(cfg, rnd), cfg.hold_q, fvi, env_kw)
            scale = rows["X"].std(axis=0)
            visited = len(rows["X"])
            meta["scale"] = scale.tolist()
        else:  # the states the policy of the rows so far visits
            pol = TableLookahead(BeatTable.concat(parts, scale), fvi, cfg.hold_q)
            rows = _collect(env_id, pol, cfg.n_envs, _seeds(cfg, rnd), cfg.hold_q, fvi, env_kw)
            visited = len(rows["X"])
            if cfg.keep == "disagree":  # the states where the table decides otherwise
                exact = best_candidate(fvi, rows["F"].astype(np.float32).astype(np.float64),
                                       rows["ok"])
                rows = {k: v[pol.choice(rows["X"]) != exact] for k, v in rows.items()}
        save_rows(_rows_file(out, rnd), rows)
        parts = _load_rows(out, rnd + 1)  # act on what is stored
        pol = TableLookahead(BeatTable.concat(parts, scale), fvi, cfg.hold_q)
        eps = rollout(env_id, pol, cfg.eval_seed, cfg.eval_episodes, env_kwargs=env_kw)
        succ = float(np.mean([bool(e.success) for e in eps]))
        runner.improves(succ)
        n_rows = int(sum(len(p["X"]) for p in parts))
        return ({"rows": n_rows, "new_rows": int(len(rows["X"])), "visited": visited,
                 "eval_success": succ},
                {"eval_success": f"{succ:.3f}", "rows": n_rows})

    return runner.run(one_round)


def best_round(meta: dict[str, Any]) -> int:
    """The round of the highest evaluation (the later one on ties: more rows)."""
    rounds = meta.get("rounds") or []
    if not rounds:
        raise ValueError("the run has no finished round")
    return max(rounds, key=lambda r: (r["eval_success"], r["round"]))["round"]


def export(run: str | Path, dest: str | Path, hold_q: float | None = None,
           sensor_noise: float | None = None) -> Path:
    """Write the best round's rows to ``dest/table.npz`` beside ``model.json``,
    ``best_value.pt``, ``meta.json`` and ``config.json`` (the per-round files stay behind).
    ``hold_q``: the policy's LQR window, if other than the run's (the rows lie outside the
    run's; a wider window hands over earlier, which costs nothing without noise and helps
    under it). ``sensor_noise``: the observation noise (in observation scales) the policy's
    filter assumes (:class:`lce_jump_env.control.beattable.SectionFilter`); None: no filter, the policy
    acts on the sensed state."""
    run = Path(run)
    mp = run / "meta.json"
    if not mp.is_file():
        raise FileNotFoundError(f"{run} lacks meta.json: not an agents.tabulate run")
    meta = json.loads(mp.read_text())
    r = best_round(meta)
    dest = export_files(run, dest, ("model.json", "best_value.pt", "meta.json", "config.json"),
                        "agents.tabulate")
    table = BeatTable.concat(_load_rows(run, r + 1), np.asarray(meta["scale"]))
    table.save(Path(dest) / TABLE_FILE)
    m = json.loads((Path(dest) / "model.json").read_text())
    m["table_round"], m["table_rows"] = r, len(table)
    if hold_q is not None:
        m["hold_q"] = check_number("hold_q", hold_q, low=0)
    if sensor_noise is not None:
        m["sensor_noise"] = check_number("sensor_noise", sensor_noise, low=0)
    write_json(Path(dest) / "model.json", m)
    return Path(dest)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.tabulate",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--value", help="the agents.fvi model folder (default: the shipped one)")
    ap.add_argument("--out", default="runs/table_period1_cycle", help="the run folder")
    ap.add_argument("--rounds", type=int, help="rounds in all (continues a run)")
    ap.add_argument("--envs", type=int, help="envs per round")
    ap.add_argument("--keep", choices=("all", "disagree"),
                    help="a later round's rows: every state, or only where the table decides "
                         "otherwise than the exact beat")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--export", nargs=2, metavar=("RUN", "DEST"),
                    help="write a finished run's model to DEST and exit")
    ap.add_argument("--hold-q", type=float,
                    help="with --export: the exported policy's LQR window (default: the run's)")
    ap.add_argument("--sensor-noise", type=float,
                    help="with --export: estimate the state with a Kalman filter on the table's "
                         "prediction, assuming this observation noise (the env's obs_noise "
                         "units; default: no filter)")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.export:
        print(export(*args.export, hold_q=args.hold_q, sensor_noise=args.sensor_noise))
        return 0
    cpath = Path(args.out) / "config.json"
    d: dict[str, Any] = json.loads(cpath.read_text()) if cpath.is_file() else {}
    for key, val in (("value", args.value), ("rounds", args.rounds), ("n_envs", args.envs),
                     ("seed", args.seed), ("keep", args.keep)):
        if val is not None:
            d[key] = val
    cfg = TableConfig.from_dict(d)
    cmd = command_line("agents.tabulate", argv)
    meta = train(cfg, args.out, progress=not args.no_progress, command=cmd)
    print(json.dumps({"status": meta.get("status"), "best_eval_success": meta.get("best_eval_success"),
                      "rounds": len(meta["rounds"]),
                      "wall_minutes": round(meta["wall_seconds_total"] / 60, 1)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
