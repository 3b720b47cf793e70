"""Build and measure the period-2 hold-scan policy: a beat table that lets a plant off the model
settle on its own period-2 orbit (:mod:`lce_jump_env.control.holdscan`).

    python -m agents.scan_table --config configs/table_scan_period2_cycle.yaml \\
        --out lce_jump_env/models/table_scan_period2_cycle
    python -m agents.scan_table --measure lce_jump_env/models/table_scan_period2_cycle \\
        --jitter 0 0.02 0.05 --episodes 64

The build trains nothing: it copies the base table folder (``base``: ``model.json``,
``best_value.pt``, ``table.npz``; its own training time is the base's) and adds the
``hold_scan`` block of the policy's settings to its ``model.json``, with a ``meta.json`` of the
command and a ``config.json`` of the settings. ``--measure`` runs a folder's policy on the
selection seeds (50000 ..; never the benchmark's 20000 ..) beside the constant ``a = -0.8`` on
the same plants and prints the success, how many successes are a genuine period 2 (the last 10
returns all differ from their predecessor by more than the task's tolerance, not a period-1
orbit that also passes ``|h_n - h_(n-2)| < 0.05``) and the paired counts; ``--set KEY=VALUE``
replaces some of the policy's settings to measure a choice.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .lib.provenance import command_line, provenance, write_json
from .lib.settings import load_settings_file

__all__ = ["BASE_FILES", "export", "measure"]

#: the files of the base table folder the policy reads
BASE_FILES = ("model.json", "best_value.pt", "table.npz")
#: the env of the period-2 case and the seeds the settings are chosen on
ENV_ID = "LCEBalloonJumpPeriod2Cycle-v0"
SELECTION_SEED = 50_000


def export(config: dict[str, Any], dest: str | Path, command: str = "") -> Path:
    """Write the model folder ``dest``: the base table of ``config["base"]`` with the
    ``hold_scan`` block of the other settings (checked as the loader checks them)."""
    from lce_jump_env.control.holdscan import check_settings

    cfg = dict(config)
    if "base" not in cfg:
        raise ValueError("scan_table: the config needs 'base', the table folder it builds on")
    base = Path(cfg.pop("base"))
    for f in BASE_FILES:
        if not (base / f).is_file():
            raise FileNotFoundError(f"{base / f} is missing: base must be an agents.tabulate "
                                    f"model folder (e.g. lce_jump_env/models/table_period2_cycle)")
    settings = check_settings(cfg, "scan_table config")
    t0 = time.time()
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    for f in BASE_FILES[1:]:
        shutil.copy2(base / f, dest / f)
    m = json.loads((base / "model.json").read_text())
    m["value_from"] = m.get("value_from", str(base))
    m["table_from"] = str(base)
    m["hold_scan"] = settings
    write_json(dest / "model.json", m)
    write_json(dest / "config.json", {"base": str(base), **settings})
    # the base table's record (its rounds and training time: the policy's training is the
    # base's; the build adds seconds), then this build's
    bm = base / "meta.json"
    meta = json.loads(bm.read_text()) if bm.is_file() else {}
    meta.update({"algo": "scan_table", "base": str(base),
                 "build_seconds": round(time.time() - t0, 1), **provenance(),
                 "commands": [*meta.get("commands", []), *([command] if command else [])],
                 "status": "finished"})
    write_json(dest / "meta.json", meta)
    return dest


def _episodes(ctrl: Any, seeds: Sequence[int], kw: dict[str, Any]
              ) -> tuple[np.ndarray, np.ndarray]:
    """``(success, genuine)`` of the batch controller ``ctrl`` on one episode per seed: success
    is ``is_success`` at the episode's end, genuine a success whose last 10 returns each differ
    from the return before by more than 0.05 (read from the simulator's record of the returns,
    for the measurement only)."""
    import gymnasium as gym

    from lce_jump_env.plant import plant_of

    n = len(seeds)
    steps = int(gym.spec(ENV_ID).max_episode_steps)
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                        max_episode_steps=steps, **kw)
    obs, info = venv.reset(seed=list(seeds))
    ctrl.reset(list(seeds))
    plant = plant_of(venv)
    succ = np.zeros(n, bool)
    for k in range(steps):
        # the controllers measured here read the observation only (no info)
        a = np.clip(np.asarray(ctrl.act_batch(obs, None), np.float64).reshape(n, -1), -1, 1)
        obs, _, _, _, info = venv.step(a.astype(np.float32))
        if k == steps - 1:
            succ = np.asarray(info.get("is_success"), bool) & np.asarray(
                info.get("_is_success", True), bool)
    genuine = np.zeros(n, bool)
    for i in range(n):
        h = np.asarray(plant.apex_history(i))
        genuine[i] = succ[i] and len(h) >= 11 and np.abs(np.diff(h[-11:])).min() > 0.05
    venv.close()
    return succ, genuine


class _Constant:
    def __init__(self, a: float):
        self.a = float(a)

    def reset(self, seeds: Sequence[int]) -> None:
        pass

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        return np.full((len(obs), 1), self.a)


def measure(folder: str | Path, jitter: float, noise: float = 0.0, observe_phi: bool = True,
            n: int = 64, seed: int = SELECTION_SEED, settings: dict[str, Any] | None = None,
            constant: float | None = -0.8) -> dict[str, Any]:
    """The policy of ``folder`` (its settings replaced by ``settings``) and the constant
    ``constant`` on the same ``n`` plants (seeds ``seed ..``, ``param_jitter=jitter``,
    ``obs_noise=noise``): success, genuine period 2, and the paired counts (the constant's
    entries None with ``constant=None``)."""
    from lce_jump_env.control.holdscan import check_settings
    from lce_jump_env.control.policies import load_policy

    pol = load_policy(folder)
    if not hasattr(pol, "settings"):
        raise ValueError(f"{folder}: not a hold-scan table (agents.scan_table)")
    pol.settings = check_settings({**pol.settings, **(settings or {})}, "--set")
    kw: dict[str, Any] = {}
    if jitter:
        kw["param_jitter"] = float(jitter)
    if noise:
        kw["obs_noise"] = float(noise)
    if not observe_phi:
        kw["observe_phi"] = False
    seeds = list(range(seed, seed + n))
    s, g = _episodes(pol.batch(n), seeds, kw)
    if constant is None:
        return {"success": s, "genuine": g, "constant": None, "constant_genuine": None,
                "only_policy": None, "only_constant": None}
    c, cg = _episodes(_Constant(constant), seeds, kw)
    return {"success": s, "genuine": g, "constant": c, "constant_genuine": cg,
            "only_policy": int((s & ~c).sum()), "only_constant": int((c & ~s).sum())}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.scan_table",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--config", help="a YAML file: base (the table folder) and the hold_scan "
                    "settings")
    ap.add_argument("--out", help="the model folder to write")
    ap.add_argument("--measure", metavar="FOLDER", help="measure the policy of FOLDER on the "
                    "selection seeds beside the constant a = -0.8")
    ap.add_argument("--jitter", type=float, nargs="+", default=[0.02])
    ap.add_argument("--noise", type=float, default=0.0)
    ap.add_argument("--no-phi", action="store_true", help="with --measure: phi unobserved")
    ap.add_argument("--episodes", type=int, default=64)
    ap.add_argument("--seed", type=int, default=SELECTION_SEED,
                    help="with --measure: the first seed (default the selection seeds 50000 ..; "
                         "choose settings there, never on the benchmark's 20000 ..)")
    ap.add_argument("--no-constant", action="store_true",
                    help="with --measure: skip the constant's episodes")
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                    help="with --measure: replace the policy's settings (JSON values), e.g. "
                         "settle_beats=32 'holds=[-0.8]'")
    args = ap.parse_args(argv)
    if args.measure:
        over = {k: json.loads(v) for k, v in (kv.split("=", 1) for kv in args.set)}
        for jit in args.jitter:
            t0 = time.time()
            r = measure(args.measure, jit, args.noise, not args.no_phi, n=args.episodes,
                        seed=args.seed, settings=over, constant=None if args.no_constant else -0.8)
            s, c = r["success"], r["constant"]
            if c is None:
                print(f"+-{jit:g}, noise {args.noise:g}{', ' + ' '.join(args.set) if args.set else ''}"
                      f": policy {int(s.sum())}/{s.size} (genuine period 2: "
                      f"{int(r['genuine'].sum())}) ({time.time() - t0:.0f} s)", flush=True)
                continue
            print(f"+-{jit:g}, noise {args.noise:g}, phi {'un' if args.no_phi else ''}observed"
                  f"{', ' + ' '.join(args.set) if args.set else ''}: policy {int(s.sum())}/"
                  f"{s.size} (genuine period 2: {int(r['genuine'].sum())}), constant -0.8 "
                  f"{int(c.sum())}/{c.size}; only policy : only constant {r['only_policy']} : "
                  f"{r['only_constant']} ({time.time() - t0:.0f} s)", flush=True)
        return 0
    if not args.config or not args.out:
        ap.error("give --config and --out to build, or --measure FOLDER")
    cfg = load_settings_file(args.config, "scan_table")
    print(export(cfg, args.out, command_line("agents.scan_table", argv)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
