"""Build the adaptive period-1 table policy: a beat table that identifies the plant it is on.

    python -m agents.adapt_table --config configs/table_adaptive_period1_apex.yaml \\
        --out runs/table_adaptive_period1_apex
    python -m agents.adapt_table --out runs/table_adaptive_period1_apex \\
        --export lce_jump_env/models/table_adaptive_period1_apex

Why: a plant drawn a few per cent off the model has its own unstable period-1 orbit, and the
shipped ``table_period1_apex`` aims at the model's (4 % of the +-2 % plants). This script adds
to that table what :class:`lce_jump_env.control.tableadapt.AdaptiveTableLookahead` needs to
aim at the plant's own orbit without a simulator (:mod:`lce_jump_env.control.tableadapt`):

1. ``jtheta.npz``: ``J_theta`` (the successor's sensitivity to the 11 relative parameter
   offsets) of every row and candidate of the base table, by central differences;
2. ``ident.npz``: the identification table, the beat under ``a = 0`` at the nominal parameters
   with ``J_x`` and ``J_theta`` at the states of the chaos of plants drawn from the family
   (``ident_jitters`` / ``ident_envs``, seeds ``ident_seed + 100000 i ..``, never the
   selection seeds 50000.. or the benchmark's 20000..);
3. ``orbits.npz``: the period-1 fixed points (Newton on the section map) of ``orbit_samples``
   parameter sets drawn within ``+-orbit_range``, with ``A``, ``B`` and the orbit's sensitivity
   ``(I - A)^-1 J_theta``.

Each step writes its file when done; a rerun of the same command continues after the last
finished step. ``--export`` writes the model folder: the base table's ``model.json`` (kind
``table`` with an ``adaptive`` block of the policy's settings), ``best_value.pt``,
``table.npz`` and the three files above, ``meta.json`` and ``config.json``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lce_jump_env.params import check_number

from .lib.provenance import command_line, provenance, save_npz, write_json
from .lib.settings import load_settings_file, settings_from_dict

__all__ = ["AdaptConfig", "build", "export", "STEPS"]

#: the files of the build's steps, in order
STEPS = ("jtheta.npz", "ident.npz", "orbits.npz")
#: the policy's files (copied from the base table folder)
_BASE_FILES = ("model.json", "best_value.pt", "table.npz")


@dataclass(frozen=True)
class AdaptConfig:
    """Settings of :func:`build` and of the exported policy (see the module docstring)."""

    env_id: str = "LCEBalloonJumpApex-v0"
    #: the table policy whose rows and value the adaptive policy uses
    base: str = "lce_jump_env/models/table_period1_apex"
    ident_jitters: tuple[float, ...] = (0.05, 0.03)
    ident_envs: tuple[int, ...] = (256, 512)
    ident_beats: int = 120
    ident_seed: int = 1000
    orbit_samples: int = 6000
    orbit_range: float = 0.06
    orbit_seed: int = 1
    #: the policy: the jitter its identification assumes (prior and bounds), the decisions of
    #: the nominal light before it identifies, the lookahead's depth, the LQR's window and the
    #: reference's refinement
    jitter: float = 0.05
    id_beats: int = 20
    depth: int = 2
    hold_q: float = 1.0
    refine: float = 0.0
    #: the sensor noise (observation scales) the identification and the state filter after
    #: it assume; None: no filter, and an exact sensor for the identification
    sensor_noise: float | None = None
    #: the nominal gate: where the nominal model's one-beat error (median over the first
    #: id_beats, scaled) is below nominal_rms the policy acts as the nominal table policy
    #: (0: never), its section filter assuming nominal_noise (None: no filter)
    nominal_rms: float = 0.0
    nominal_noise: float | None = None
    env_kwargs: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.ident_jitters) != len(self.ident_envs) or not self.ident_envs:
            raise ValueError("AdaptConfig: ident_jitters and ident_envs must be lists of the "
                             "same length >= 1")
        for j in self.ident_jitters:
            check_number("AdaptConfig.ident_jitters", j, low=0, high=0.2)
        for n in self.ident_envs:
            check_number("AdaptConfig.ident_envs", n, integer=True, low=1)
        for f in ("ident_beats", "orbit_samples"):
            check_number(f"AdaptConfig.{f}", getattr(self, f), integer=True, low=1)
        for f in ("ident_seed", "orbit_seed", "id_beats"):
            check_number(f"AdaptConfig.{f}", getattr(self, f), integer=True, low=0)
        check_number("AdaptConfig.orbit_range", self.orbit_range, low=0, strict=True, high=0.2)
        check_number("AdaptConfig.jitter", self.jitter, low=0, strict=True, high=0.2)
        check_number("AdaptConfig.hold_q", self.hold_q, low=0)
        check_number("AdaptConfig.refine", self.refine, low=0, high=1)
        for f in ("sensor_noise", "nominal_noise"):
            if getattr(self, f) is not None:
                check_number(f"AdaptConfig.{f}", getattr(self, f), low=0, high=1)
        check_number("AdaptConfig.nominal_rms", self.nominal_rms, low=0, high=1e3)
        if self.depth not in (1, 2):
            raise ValueError(f"AdaptConfig.depth must be 1 or 2, got {self.depth!r}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "AdaptConfig":
        d = dict(d)
        for k in ("ident_jitters", "ident_envs"):
            if k in d:
                d[k] = tuple(d[k])
        return settings_from_dict(cls, d)

    def policy_settings(self) -> dict[str, Any]:
        return {"jitter": self.jitter, "id_beats": self.id_beats, "depth": self.depth,
                "hold_q": self.hold_q, "refine": self.refine, "sensor_noise": self.sensor_noise,
                "nominal_rms": self.nominal_rms, "nominal_noise": self.nominal_noise}

    def table_settings(self) -> dict[str, Any]:
        """The settings the build's tables depend on (the policy's own may change without
        recomputing them: a rerun then only re-exports)."""
        d = asdict(self)
        for k in self.policy_settings():
            d.pop(k)
        return d


def _template() -> tuple[Any, dict[str, np.ndarray], np.ndarray]:
    from lce_jump_env.control.adaptive import hold_template

    return hold_template("apex")


def _jtheta(cfg: AdaptConfig) -> dict[str, np.ndarray]:
    from lce_jump_env.control.beattable import BeatTable
    from lce_jump_env.control.tableadapt import table_jtheta

    config, tpl, _ = _template()
    base = Path(cfg.base)
    m = json.loads((base / "model.json").read_text())
    table = BeatTable.load(base / m.get("table", "table.npz"))
    cands = np.linspace(-1, 1, int(m["n_candidates"]))
    Jt, err = table_jtheta(config, tpl, table, cands)
    return {"Jtheta": np.clip(Jt, -6e4, 6e4).astype(np.float16), "recompute_error": err}


def _ident(cfg: AdaptConfig) -> dict[str, np.ndarray]:
    import gymnasium as gym

    from lce_jump_env.control.tableadapt import IdentTable, row_sensitivities
    from lce_jump_env.plant import plant_of

    config, tpl, _ = _template()
    Xs = []
    for i, (jit, n) in enumerate(zip(cfg.ident_jitters, cfg.ident_envs)):
        venv = gym.make_vec(cfg.env_id, num_envs=int(n), vectorization_mode="vector_entry_point",
                            **{**cfg.env_kwargs, "param_jitter": float(jit)})
        try:
            venv.reset(seed=cfg.ident_seed + 100_000 * i)
            plant = plant_of(venv, "adapt_table")
            for _ in range(cfg.ident_beats):
                Xs.append(plant.section_state(cols=[0, 2, 3, 4]).copy())
                venv.step(np.zeros((int(n), 1), np.float32))
        finally:
            venv.close()
    X = np.concatenate(Xs)
    s = row_sensitivities(config, tpl, X, np.zeros(len(X)))
    return IdentTable(X, s["F"], s["Jx"], s["Jt"], s["ok"]).arrays()


def _orbits(cfg: AdaptConfig) -> dict[str, np.ndarray]:
    from lce_jump_env.control.adaptive import section_template
    from lce_jump_env.control.identify import fixed_point, sensitivities

    config, tpl, x0 = _template()
    nom = config.plant.params.as_array()
    rng = np.random.default_rng([cfg.orbit_seed, 25])
    th = np.vstack([np.zeros((1, nom.size)),
                    rng.uniform(-cfg.orbit_range, cfg.orbit_range, (cfg.orbit_samples, nom.size))])
    fp = fixed_point(config, tpl, nom * (1 + th), x0)
    good = fp.residual < 1e-9
    th, x, A, B = th[good], fp.x[good], fp.A[good], fp.B[good]
    n = len(th)
    snap = section_template({k: np.repeat(v, n, 0) for k, v in tpl.items()}, config, x)
    s = sensitivities(config, snap, np.zeros(n), nom * (1 + th), X=x, jx=False, ja=False)
    # J_theta of each sample is in the offsets about its own parameters: d theta = (1 + th) du
    M = np.linalg.solve(np.eye(4)[None] - A, s.Jtheta / (1 + th)[:, None, :])
    return {"theta": th, "x": x, "A": A, "B": B, "M": M}


_BUILDERS = {"jtheta.npz": _jtheta, "ident.npz": _ident, "orbits.npz": _orbits}


def build(cfg: AdaptConfig, out: str | Path, command: str | None = None) -> dict[str, Any]:
    """Run (or continue) the build into ``out``; returns ``meta``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cpath, mpath = out / "config.json", out / "meta.json"
    if cpath.is_file():
        old = AdaptConfig.from_dict(json.loads(cpath.read_text()))
        if json.loads(json.dumps(old.table_settings())) != \
                json.loads(json.dumps(cfg.table_settings())):
            raise ValueError(f"{out} was built with other settings ({cpath}); use a new --out")
    write_json(cpath, asdict(cfg))
    meta = json.loads(mpath.read_text()) if mpath.is_file() else {
        "algo": "adapt_table", "env_id": cfg.env_id, "steps": {}, "wall_seconds_total": 0.0,
        **provenance()}
    meta.setdefault("commands", []).append(command or "agents.adapt_table.build")
    for name in STEPS:
        if (out / name).is_file():
            continue
        t = time.time()
        arrays = _BUILDERS[name](cfg)
        save_npz(out / name, compressed=True, **arrays)
        dt = time.time() - t
        meta["steps"][name] = {"wall_seconds": round(dt, 1),
                               "rows": int(len(next(iter(arrays.values()))))}
        meta["wall_seconds_total"] = float(meta["wall_seconds_total"]) + dt
        write_json(mpath, meta)
        print(f"{name}: {meta['steps'][name]}", flush=True)
    meta["status"] = "finished"
    write_json(mpath, meta)
    return meta


def export(run: str | Path, dest: str | Path) -> Path:
    """Write the model folder of a finished build ``run`` to ``dest``."""
    run, dest = Path(run), Path(dest)
    mp = run / "meta.json"
    if not mp.is_file() or json.loads(mp.read_text()).get("status") != "finished":
        raise FileNotFoundError(f"{run}: not a finished agents.adapt_table build")
    cfg = AdaptConfig.from_dict(json.loads((run / "config.json").read_text()))
    base = Path(cfg.base)
    dest.mkdir(parents=True, exist_ok=True)
    for f in _BASE_FILES:
        shutil.copy2(base / f, dest / f)
    for f in (*STEPS, "meta.json", "config.json"):
        shutil.copy2(run / f, dest / f)
    m = json.loads((base / "model.json").read_text())
    # the chain of what it builds on (the training time adds up along value_from)
    m["value_from"] = str(cfg.base)
    # the same env as the base's (LCEBalloonJumpCycle-v0 with decision='apex'), by the id that
    # this build's config and meta name
    m["env_id"], m["env_kwargs"] = cfg.env_id, dict(cfg.env_kwargs)
    m["adaptive"] = {**cfg.policy_settings(), "jtheta": "jtheta.npz", "ident": "ident.npz",
                     "orbits": "orbits.npz"}
    m.pop("sensor_noise", None)
    write_json(dest / "model.json", m)
    return dest


def measure_success(folder: str | Path, jitter: float, noise: float = 0.0,
                    observe_phi: bool = True, seed: int = 50_000, n: int = 32,
                    settings: dict[str, Any] | None = None) -> np.ndarray:
    """The success (``is_success`` at the episode's end) of the policy of ``folder`` on ``n``
    episodes of its env (seeds ``seed ..``: the selection seeds by default) with
    ``param_jitter=jitter``, ``obs_noise=noise`` and ``observe_phi``; ``settings`` replace
    some of the policy's own (``adaptive`` in its ``model.json``: to measure a choice)."""
    from lce_jump_env.control.controllers import rollout
    from lce_jump_env.control.policies import load_policy

    pol = load_policy(folder)
    bad = sorted(set(settings or {}) - set(pol.settings))
    if bad:
        raise ValueError(f"--set {bad}: not settings of the policy; it has {sorted(pol.settings)}")
    pol.settings.update(settings or {})
    kw = {**pol.env_kwargs, "param_jitter": jitter, "obs_noise": noise,
          "observe_phi": observe_phi}
    eps = rollout(pol.env_id, pol.batch(n), seed, n, kw)
    return np.array([bool(e.success) for e in eps])


def measure_identification(folder: str | Path, jitter: float, beats: int = 20,
                           noise: float = 0.0, seed: int = 50_000, n: int = 16
                           ) -> dict[str, np.ndarray]:
    """The scaled distance of the identified orbit (the policy's tables, from the first
    ``beats`` beats of the chaos under ``a = 0`` as the policy sees them), of the orbit
    table's orbit at the plant's true offsets (``true_theta``: what the orbit table alone
    misses) and of the nominal orbit from each plant's own (Newton on its true parameters, read
    for the measurement only), and the nominal model's one-beat error the gate reads
    (``residual``, :meth:`~lce_jump_env.control.tableadapt.IdentTable.nominal_residual`), on
    ``n`` plants of ``param_jitter=jitter`` (seeds ``seed ..``)."""
    from lce_jump_env.control.identify import fixed_point, scaled_distance
    from lce_jump_env.control.policies import load_policy
    from lce_jump_env.control.tableadapt import chaos_record

    pol = load_policy(folder)
    H, true = chaos_record(pol, n, seed, beats, param_jitter=jitter, obs_noise=noise)
    th = np.array([pol.ident.identify(H[:-1, g], H[1:, g], pol.settings["jitter"], noise)
                   for g in range(n)])
    config, tpl, x0 = _template()
    fp = fixed_point(config, tpl, true, x0)
    nom = fixed_point(config, tpl, config.plant.params.as_array(), x0)
    x_id, _, _ = pol.orbits.orbit(th)
    x_true, _, _ = pol.orbits.orbit(true / config.plant.params.as_array() - 1.0)
    found = fp.residual < 1e-9
    res = np.array([pol.ident.nominal_residual(H[:-1, g], H[1:, g]) for g in range(n)])
    return {"identified": np.where(found, scaled_distance(x_id, fp.x, config), np.nan),
            "true_theta": np.where(found, scaled_distance(x_true, fp.x, config), np.nan),
            "nominal": np.where(found, scaled_distance(nom.x, fp.x, config), np.nan),
            "residual": res}


def load_policy_settings(folder: str | Path) -> dict[str, Any]:
    """The ``adaptive`` block of a model folder's ``model.json`` (for the printout)."""
    return dict(json.loads((Path(folder) / "model.json").read_text()).get("adaptive") or {})


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.adapt_table",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--config", help="a YAML file of AdaptConfig settings")
    ap.add_argument("--out", default="runs/table_adaptive_period1_apex", help="the run folder")
    ap.add_argument("--export", metavar="DEST", help="write the finished run's model to DEST")
    ap.add_argument("--measure", metavar="FOLDER", help="measure the policy of FOLDER on the "
                    "selection seeds (success, or with --identification the orbit's error)")
    ap.add_argument("--identification", action="store_true")
    ap.add_argument("--jitter", type=float, nargs="+", default=[0.02])
    ap.add_argument("--noise", type=float, default=0.0)
    ap.add_argument("--no-phi", action="store_true", help="with --measure: phi unobserved")
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--beats", type=int, default=20)
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                    help="with --measure: replace the policy's settings (JSON values), e.g. "
                         "depth=1 id_beats=30 sensor_noise=0.001")
    args = ap.parse_args(argv)
    if args.measure:
        for jit in args.jitter:
            if args.identification:
                d = measure_identification(args.measure, jit, args.beats, args.noise,
                                           n=args.episodes)
                di, dn, dt, r = d["identified"], d["nominal"], d["true_theta"], d["residual"]
                gate = load_policy_settings(args.measure).get("nominal_rms", 0.0)
                print(f"+-{jit:g}, noise {args.noise:g}, {args.beats} beats: identified orbit "
                      f"off median {np.nanmedian(di):.1e}, max {np.nanmax(di):.1e}, within "
                      f"1e-2 {int((di < 1e-2).sum())}/{int(np.isfinite(di).sum())}; the orbit "
                      f"table at the true offsets off median {np.nanmedian(dt):.1e}, max "
                      f"{np.nanmax(dt):.1e}, within 3e-3 {int((dt < 3e-3).sum())}; nominal "
                      f"orbit off median {np.nanmedian(dn):.3f}; the gate's residual min "
                      f"{r.min():.1e}, median {np.median(r):.1e}, max {r.max():.1e}, below "
                      f"{gate:g}: {int((r < gate).sum())}/{r.size}", flush=True)
            else:
                over = {k: json.loads(v) for k, v in (kv.split("=", 1) for kv in args.set)}
                s = measure_success(args.measure, jit, args.noise, not args.no_phi,
                                    n=args.episodes, settings=over)
                print(f"+-{jit:g}, noise {args.noise:g}, phi {'un' if args.no_phi else ''}"
                      f"observed{', ' + ' '.join(args.set) if args.set else ''}: "
                      f"{int(s.sum())}/{s.size} "
                      f"{''.join(map(str, s.astype(int)))}", flush=True)
        return 0
    if args.export:
        print(export(args.out, args.export))
        return 0
    cpath = Path(args.out) / "config.json"
    d = load_settings_file(args.config, "AdaptConfig") if args.config else (
        json.loads(cpath.read_text()) if cpath.is_file() else {})
    meta = build(AdaptConfig.from_dict(d), args.out, command_line("agents.adapt_table", argv))
    print(json.dumps({"status": meta["status"],
                      "wall_minutes": round(meta["wall_seconds_total"] / 60, 1)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
