"""One-step lookahead on the env's exact one-beat model, with a fitted value (the controller
that :mod:`agents.fvi` trains).

The state is the section state ``x = (y, ydot, r, phi)`` at a maximum of ``r``, where the
one-decision-per-cycle env acts (or ``(y, r, rdot, phi)`` at an apex, where the one-decision-per-apex
env acts; there the height is read from the apex record, exact in the env's sensor model, and
``ydot = 0``); :class:`OneBeat` simulates ``x' = F(x, a)`` for every candidate
action on copies of the env's :class:`~lce_jump_env.plant.BalloonBatch`; the reward
(:class:`OrbitReward`) is ``exp(-q(x'))``, ``q`` the scaled LQR cost-to-go of the deviation from
the orbit (:func:`lqr_cost`), and :class:`FVIController` takes the best ``r + gamma V``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lce_jump_env.plant import SECTION_IDX, BalloonBatch, plant_of

from .lqr import dlqr
from .section import periodic_orbit, section_layout, section_model

__all__ = ["lqr_cost", "periodic_cost", "OrbitReward", "OneBeat", "value_net", "predict_value",
           "check_section_env", "FVIController"]


def lqr_cost(env_id: str, env_kwargs: dict | None = None) -> dict[str, Any]:
    """The orbit ``x*``, the LQR cost-to-go matrix ``P`` (``Q = I``, ``R = 1e-4``) and ``rho``,
    the ``q = d P d`` at which ``|K d| = 1`` first happens (the band's edge), on the section of
    the env's decision mode (``section_columns``: its state columns)."""
    mdl = section_model(env_id, env_kwargs=env_kwargs)
    _, P = dlqr(mdl.A, mdl.B, np.eye(4), np.array([[1e-4]]))
    K = mdl.K
    rho = 1.0 / float(K @ np.linalg.solve(P, K))
    return {"x_star": mdl.x_star.tolist(), "P": P.tolist(), "rho": rho, "K": K.tolist(),
            "section_residual": mdl.residual, "section_columns": list(mdl.cols)}


#: the deviation (per section coordinate, times ``HOLD_SCALE``) at which ``q = 1`` for a stable
#: orbit held by a constant: from 1e-2 (y units) 99 % of the starts near the period-2 orbit at
#: a = -0.8 converge under the constant, from 3e-2 about 80 %
HOLD_WEIGHTS = np.array([1.0, 1.0, 0.3, 0.15])
HOLD_SCALE = 1e-2


def periodic_cost(env_id: str, period: int, action: float, env_kwargs: dict | None = None,
                  seed: int = 0) -> dict[str, Any]:
    """The model of a *stable* period-``period`` orbit held by the constant ``action``
    (:func:`lce_jump_env.control.section.periodic_orbit`): its section states ``x_star`` (k, 4), the
    cost-to-go matrices ``P`` (k, 4, 4) of a deviation under the constant (``Q = I``, the
    periodic Lyapunov equation ``P_i = I + A_i' P_(i+1) A_i``), ``rho`` (``q = 1`` at the
    expected ``d P d`` of a deviation ``HOLD_SCALE * HOLD_WEIGHTS * N(0, 1)``), gains ``K = 0``
    and ``hold_action``: near the orbit the controller holds the constant."""
    orb = periodic_orbit(env_id, period, action, env_kwargs=env_kwargs, seed=seed)
    if not np.abs(orb.multipliers).max() < 1.0:
        raise ValueError(f"periodic_cost: the period-{period} orbit at a = {action:g} is not "
                         f"stable (|multipliers| {np.abs(orb.multipliers).round(3).tolist()})")
    k = len(orb.points)
    P = np.stack([np.eye(4)] * k)
    for _ in range(10_000):
        new = np.stack([np.eye(4) + orb.A[i].T @ P[(i + 1) % k] @ orb.A[i] for i in range(k)])
        done = np.abs(new - P).max() <= 1e-12 * np.abs(new).max()
        P = new
        if done:
            break
    P = 0.5 * (P + P.transpose(0, 2, 1))
    w2 = (HOLD_SCALE * HOLD_WEIGHTS) ** 2
    rho = float(np.mean([(np.diag(Pi) * w2).sum() for Pi in P]))
    return {"x_star": orb.points.tolist(), "P": P.tolist(), "rho": rho,
            "K": np.zeros((k, 4)).tolist(), "hold_action": float(action), "period": k,
            "section_residual": orb.residual,
            "multipliers": np.abs(orb.multipliers).round(6).tolist()}



class OrbitReward:
    """The reward ``exp(-q(x))`` of section states ``x``, ``q = d P d / rho`` the scaled LQR
    cost-to-go of the deviation ``d = x - x*`` (:func:`lqr_cost`), and the features of the
    value net (the scaled deviation and ``log q``). For an orbit of several section states
    (:func:`periodic_cost`: ``x_star`` (k, 4), ``P`` (k, 4, 4)) ``q`` is the least over them
    (:meth:`nearest` names which) and the deviation of the features is from the first."""

    def __init__(self, model: dict[str, Any]):
        self.xs = np.asarray(model["x_star"], float)
        self.P = np.asarray(model["P"], float)
        self.rho = float(model["rho"])
        self.scale = np.asarray(model["scale"], float) if "scale" in model else np.ones(4)
        self.points = self.xs.reshape(-1, 4)
        self.Ps = self.P.reshape(-1, 4, 4)
        if len(self.points) != len(self.Ps):
            raise ValueError(f"OrbitReward: {len(self.points)} orbit states but "
                             f"{len(self.Ps)} cost matrices")

    def _qs(self, X: np.ndarray) -> np.ndarray:
        """``q`` of every orbit state, (..., k)."""
        return np.stack([np.einsum("...i,ij,...j->...", X - x, P, X - x) / self.rho
                         for x, P in zip(self.points, self.Ps)], axis=-1)

    def q(self, X: np.ndarray) -> np.ndarray:
        if self.xs.ndim == 1:  # one orbit state: the period-1 arithmetic, to the last bit
            d = X - self.xs
            return np.einsum("...i,ij,...j->...", d, self.P, d) / self.rho
        return self._qs(X).min(axis=-1)

    def nearest(self, X: np.ndarray) -> np.ndarray:
        """The index of the orbit state of least ``q`` (0 for a period-1 orbit)."""
        if self.xs.ndim == 1:
            return np.zeros(np.shape(X)[:-1], dtype=np.int64)
        return self._qs(X).argmin(axis=-1)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return np.exp(-self.q(X))

    def features(self, X: np.ndarray) -> np.ndarray:
        z = (X - self.points[0]) / self.scale
        lq = np.log(self.q(X) + 1e-6)[..., None] / 5.0
        return np.concatenate([z, lq], axis=-1).astype(np.float32)



class OneBeat:
    """Next section states ``F(x, a)`` of many env snapshots for each candidate action, on
    copies of the env's batch (float32 actions, as the env receives them)."""

    def __init__(self, config: Any, cands: np.ndarray, rows: int = 256):
        self.cands = np.asarray(cands, np.float32)
        #: the state columns of the section of the env's decision mode
        self.cols = section_layout(config.decision, "the one-beat model")[0]
        self.per = max(1, rows)
        self.sim = BalloonBatch(self.per * self.cands.size, config, parallel=True)

    def __call__(self, snap: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """``(x', ok)``, (n, C, 4) and (n, C), of the ``n`` rows of a
        :meth:`~lce_jump_env.plant.BalloonBatch.snapshot` under each of the C candidates."""
        C, sim = self.cands.size, self.sim
        n = len(snap["S"])
        out, ok = np.empty((n, C, 4)), np.empty((n, C), bool)
        for i0 in range(0, n, self.per):
            rows = np.arange(i0, min(n, i0 + self.per))
            m = rows.size * C
            sim.restore(snap, slice(0, m), np.repeat(rows, C))
            sim.step(np.tile(self.cands, rows.size), slice(0, m))
            out[rows] = sim.section_state(slice(0, m), self.cols).reshape(rows.size, C, 4)
            ok[rows] = sim.ok[:m].reshape(rows.size, C)
        return out, ok


def value_net(hidden: int):
    """The value network of a section state's features (5 inputs, three SiLU layers)."""
    import torch

    return torch.nn.Sequential(torch.nn.Linear(5, hidden), torch.nn.SiLU(),
                               torch.nn.Linear(hidden, hidden), torch.nn.SiLU(),
                               torch.nn.Linear(hidden, hidden), torch.nn.SiLU(),
                               torch.nn.Linear(hidden, 1))


def predict_value(net: Any, rew: OrbitReward, X: np.ndarray) -> np.ndarray:
    """The value of section states ``X`` (..., 4) by the torch net (float32; for fitting)."""
    import torch

    F = torch.from_numpy(rew.features(X.reshape(-1, 4)))
    with torch.no_grad():
        v = np.concatenate([net(F[i:i + 200_000]).squeeze(-1).numpy()
                            for i in range(0, len(F), 200_000)]) if len(F) else np.zeros(0)
    return v.reshape(X.shape[:-1])


def check_section_env(plant: BalloonBatch, env_id: str) -> list[int]:
    """Raise a ``ValueError`` unless ``plant`` decides once per section (per cycle or per apex)
    on one action; its section's state columns otherwise."""
    if plant.config.decision not in ("cycle", "apex"):
        raise ValueError(f"{env_id}: fitted value iteration needs decision='cycle' (one decision "
                         "per maximum of r, e.g. LCEBalloonJumpCycle-v0) or decision='apex' "
                         "(one per apex of a jump)")
    if plant.config.act_dim != 1:
        raise ValueError(f"{env_id}: one action dimension needed, this env has "
                         f"{plant.config.act_dim}")
    return section_layout(plant.config.decision)[0]


def sensed_section(plant: BalloonBatch, S: np.ndarray) -> np.ndarray:
    """A sensed state ``S`` (n, 5) as a planner at the section of ``plant``'s decision takes it:
    at an apex the height is the apex just recorded, as the sensor read it
    (:meth:`~lce_jump_env.plant.BalloonBatch.sensed_apexes`), and ``ydot = 0`` (the section); at
    a maximum of ``r`` as sensed (and without sensor noise: the state, to the last bit).
    Modifies ``S`` in place and returns it."""
    if plant.config.decision == "apex" and plant.config.sensor.obs_noise > 0:
        S[:, 0] = plant.sensed_apexes()
        S[:, 1] = 0.0
    return S


def plant_for_fvi(venv: Any) -> BalloonBatch:
    """The plant of ``venv`` with the error message of this module."""
    return plant_of(venv, "fitted value iteration")


def check_model(model: dict[str, Any], mj: Path, d: Path) -> tuple[str, dict[str, Any]]:
    """``(env_id, env_kwargs)`` of an fvi (or table) ``model.json``, every entry checked
    (a :class:`~lce_jump_env.control.folder.ModelFolderError` naming it otherwise): a registered
    env id with valid options and a section, the orbit ``x_star`` (4,) or (k, 4) and its cost
    matrices ``P``, ``rho > 0``, the gains ``K``, ``gamma`` in (0, 1), 2 to
    :data:`~lce_jump_env.control.folder.MAX_LEVELS` candidates, the width of the value net,
    the feature ``scale`` and the section columns of the env's decision."""
    from .folder import (
        MAX_HIDDEN,
        MAX_LEVELS,
        ModelFolderError,
        check_array,
        check_float,
        check_int,
        model_env,
        section_columns_of,
    )

    env_id, env_kwargs, settings = model_env(model, mj, d, "LCEBalloonJumpCycle-v0")
    if settings.decision.mode not in ("cycle", "apex"):
        raise ModelFolderError(f"{mj}: {env_id} with {env_kwargs} decides at "
                               f"{settings.decision.mode!r}; an fvi model needs "
                               f"decision='cycle' or 'apex'")
    section_columns_of(model, mj, settings)
    for key in ("x_star", "P", "rho", "gamma", "n_candidates", "hidden"):
        if key not in model:
            raise ModelFolderError(f"{mj}: no {key!r} entry: not a model.json of agents.fvi")
    x = check_array(model["x_star"], f"{mj}: x_star", bound=1e6)
    if x.shape != (4,) and not (x.ndim == 2 and x.shape[1] == 4 and 1 <= len(x) <= 64):
        raise ModelFolderError(f"{mj}: x_star must be a section state (4,) or an orbit of them "
                               f"(k, 4), has shape {x.shape}")
    check_array(model["P"], f"{mj}: P", x.shape[:-1] + (4, 4), bound=1e300)
    check_float(model["rho"], f"{mj}: rho", 0.0, open_low=True)
    if "K" in model:
        check_array(model["K"], f"{mj}: K", x.shape, bound=1e12)
    check_float(model.get("hold_action", 0.0), f"{mj}: hold_action", -1.0, 1.0)
    check_float(model["gamma"], f"{mj}: gamma", 0.0, 1.0, open_low=True)
    if model["gamma"] == 1.0:
        raise ModelFolderError(f"{mj}: gamma must be below 1, got 1")
    check_int(model["n_candidates"], f"{mj}: n_candidates", 2, MAX_LEVELS)
    check_int(model["hidden"], f"{mj}: hidden", 1, MAX_HIDDEN)
    if "scale" in model:
        sc = check_array(model["scale"], f"{mj}: scale", (4,), bound=1e12)
        if not (sc > 0).all():
            raise ModelFolderError(f"{mj}: scale must be 4 positive numbers, got {sc.tolist()}")
    return env_id, env_kwargs


class FVIController:
    """One-step lookahead with a learned value (batch controller for
    :func:`lce_jump_env.control.controllers.rollout`): at each decision the candidate actions are simulated
    for one beat on copies of the env's core and the best ``r + gamma V`` is taken."""

    def __init__(self, net: Any, model: dict[str, Any], explore_eps: float = 0.0, seed: int = 0,
                 hold_q: float = 0.0):
        self.net, self.model = net, model
        self.rew = OrbitReward(model)
        #: near the orbit (the sensed state's scaled LQR cost-to-go ``q < hold_q``; ``q < 1``
        #: keeps the LQR's action inside the band) act with the section LQR ``-K (x - x*)``
        #: instead of the lookahead, whose greedy choice amplifies sensor noise (0: never)
        self.hold_q = float(hold_q)
        if not (np.isfinite(self.hold_q) and self.hold_q >= 0):
            raise ValueError(f"FVIController: hold_q must be a number >= 0, got {hold_q!r}")
        self.K = np.asarray(model["K"], float) if "K" in model else None
        #: the action held near an orbit of several states (a stable one held by a constant)
        self.hold_action = float(model.get("hold_action", 0.0))
        if self.hold_q > 0 and self.K is None:
            raise ValueError("FVIController: hold_q needs the section LQR's gain 'K' in the "
                             "model (agents.fvi writes it to model.json)")
        self.gamma = float(model["gamma"])
        self.cands = np.linspace(-1, 1, int(model["n_candidates"])).astype(np.float32)
        self.explore_eps = float(explore_eps)
        self.rng = np.random.default_rng([seed, 17])
        self.core = self.beat = None
        self._layers = None
        #: the state columns of the section the model was built on (r max: y, ydot, r, phi)
        self.cols = [int(c) for c in model.get("section_columns", SECTION_IDX)]

    #: the weights :meth:`load` read (arrays; the torch net is built from them on first use)
    _state: dict[str, np.ndarray] | None = None

    @property
    def net(self) -> Any:
        """The torch value network: the one trained, or built from the loaded weights on first
        use (training and the planners that refit need it; acting does not, so a loaded
        controller runs without torch)."""
        if self._net is None and self._state is not None:
            from .folder import state_tensors

            net = value_net(int(self.model["hidden"]))
            net.load_state_dict(state_tensors(self._state))
            self._net = net.eval()
        return self._net

    @net.setter
    def net(self, net: Any) -> None:
        self._net = net

    def hold_law(self, x: np.ndarray) -> np.ndarray:
        """The action near the orbit, ``clip(hold_action - K_i (x - x*_i), -1, 1)`` at the
        nearest orbit state ``i`` (the section LQR of a period-1 orbit: ``-K (x - x*)``)."""
        if self.K.ndim == 1:  # the period-1 arithmetic, to the last bit
            return np.clip(-(x - self.rew.xs) @ self.K, -1.0, 1.0)
        i = self.rew.nearest(x)
        d = x - self.rew.points[i]
        return np.clip(self.hold_action - (d * self.K[i]).sum(-1), -1.0, 1.0)

    def value(self, X: np.ndarray) -> np.ndarray:
        """The learned value of section states ``X`` (..., 4), row by row in float64
        (:func:`lce_jump_env.control.policies.mlp_forward`): a decision does not depend on the batch."""
        from .mlp import mlp_forward, torch_layers

        if self._layers is None:
            self._layers = torch_layers(self.net)
        F = self.rew.features(X.reshape(-1, 4))
        return mlp_forward(F, self._layers).reshape(X.shape[:-1])

    @classmethod
    def load(cls, folder: str | Path, best: bool = True, hold_q: float = 0.0) -> "FVIController":
        """The controller of a run or model folder (``model.json`` + ``best_value.pt``), every
        entry checked (:func:`check_model`) and the weights' shapes and values checked before
        the network is built (:mod:`lce_jump_env.control.folder`)."""
        from .folder import check_layers, layer_shapes, load_weights, read_model_json
        from .mlp import ACT_NONE, ACT_SILU, torch_layers

        d = Path(folder)
        mj, model = read_model_json(d, "agents.fvi")
        env_id, env_kwargs = check_model(model, mj, d)
        wf = d / ("best_value.pt" if best and (d / "best_value.pt").is_file() else "value.pt")
        if not wf.is_file():
            raise FileNotFoundError(f"{wf} is missing: the run has no finished round")
        hidden = int(model["hidden"])
        state = load_weights(wf, str(wf))
        want = [(hidden, 5), (hidden, hidden), (hidden, hidden), (1, hidden)]
        have = layer_shapes(state, "", str(wf))
        if have != want or len(state) != 2 * len(want):
            from .folder import ModelFolderError

            raise ModelFolderError(f"{wf} does not fit the value network of {mj}: layers "
                                   f"(out, in) {have}, the model declares {want}")
        ctrl = cls(None, model, hold_q=hold_q)
        ctrl._state = state
        ctrl._layers = torch_layers(None, state, "", ACT_SILU, last_activation=ACT_NONE)
        check_layers(ctrl._layers, str(wf), n_in=5, n_out=1)
        ctrl.env_id, ctrl.env_kwargs = env_id, env_kwargs
        return ctrl

    def attach(self, venv: Any) -> None:
        self.core = plant_for_fvi(venv)
        cols = check_section_env(self.core, self.model.get("env_id", "env"))
        if cols != self.cols:
            raise ValueError(f"this fvi model acts on the section columns {self.cols}, the env "
                             f"(decision={self.core.config.decision!r}) on {cols}: make the "
                             f"env with the model's env_kwargs")
        self.beat = OneBeat(self.core.config, self.cands, rows=self.core.n)
        self.phi_hat = None if self.core.config.sensor.observe_phi else np.full(self.core.n, 0.15)

    def reset(self, seeds: Sequence[int]) -> None:
        if getattr(self, "phi_hat", None) is not None:
            self.phi_hat[:] = 0.15

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        if self.core is None:
            raise RuntimeError("FVIController.attach(venv) must be called before act_batch")
        # the sensed state (noise, nominal model); without phi, the model's own prediction
        snap = self.core.snapshot(sensed=True, phi=self.phi_hat)
        sensed_section(self.core, snap["S"])
        Xn, ok = self.beat(snap)
        Q = self.rew(Xn) + self.gamma * self.value(Xn)
        Q[~ok] = -np.inf
        best = np.argmax(Q, axis=1)
        a = self.cands[best].astype(float)
        if self.hold_q > 0:  # near the orbit: the section LQR on the sensed section state
            x = snap["S"][:, self.cols]
            near = self.rew.q(x) < self.hold_q
            a = np.where(near, self.hold_law(x), a)
        if self.explore_eps:
            r = self.rng.random(a.size) < self.explore_eps
            a[r] = self.rng.uniform(-1, 1, int(r.sum()))
        if self.phi_hat is not None:  # phi at the next section, as the model predicts it
            k = np.abs(self.cands[None, :] - a[:, None]).argmin(1)
            nxt = Xn[np.arange(a.size), k, 3]
            self.phi_hat = np.where(ok[np.arange(a.size), k] & np.isfinite(nxt), nxt, 0.15)
        return a[:, None]

