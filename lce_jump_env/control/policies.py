"""One loader for every shipped controller, and the policy protocol the benchmark runs.

    policy = lce_jump_env.load_policy("ppo_period2_cycle")   # a shipped model, or a folder
    env = gym.make(policy.env_id, **policy.env_kwargs)
    obs, info = env.reset(seed=0)
    policy.reset(seed=0, env=env)          # checks the env; planners (needs_simulator) need it
    obs, r, term, trunc, info = env.step(policy.act(obs, info))

Given an env, ``reset`` checks that it poses the problem the policy was made for (the task, the
actuator and its band, the decision points, the observation, the model's parameters; see
:func:`check_env`): another one raises a ``ValueError`` that names each difference. The start,
the sensor and the plant's perturbations (:data:`CONDITION_OPTIONS`) may differ: that is how
the benchmark tests robustness.

A :class:`Policy` acts for one env. ``policy.batch(n)`` gives the same controller for ``n``
envs of a vector env (``reset(seeds)``, ``act_batch(obs, infos)``, and ``attach(venv)`` for
planners); row ``i`` of a batch acts exactly as the single policy does on that env, whatever
``n`` is: the network of an SB3 policy is evaluated row by row by a numba kernel with a fixed
summation order (a torch batch forward pass rounds differently with the batch size, and the
chaos amplifies a difference of 1e-7 into another outcome).

Two leagues: *policies* act from the observation alone (``needs_simulator = False``: SB3 models,
the classical controllers); *planners* read the simulator's state or simulate candidate actions
on copies of it (``needs_simulator = True``: :mod:`agents.fvi`, :mod:`lce_jump_env.control.mpc`).

Loading reads data only: the network weights from the ``policy.pth`` inside ``model.zip`` with
``torch.load(weights_only=True)`` and the architecture from the run's ``config.yaml``; the
observation statistics from ``vecnormalize.npz``. SB3's own ``.zip`` loader unpickles parts of
the file, and ``vecnormalize.pkl`` is a pickle: a pickle from someone else is code, so it is
read only with ``trust_pickle=True``.
"""

from __future__ import annotations

import functools
import io
import json
import zipfile
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from lce_jump_env.plant import SECTION_IDX

__all__ = ["Policy", "SB3Policy", "QPolicy", "TablePolicy", "PlannerPolicy", "ControllerPolicy",
           "load_policy", "shipped_models", "check_env", "CONDITION_OPTIONS", "MODELS",
           "ObsNormalizer", "mlp_forward"]

#: the controllers shipped with the package (``load_policy(name)`` finds them by name)
MODELS = Path(__file__).resolve().parent.parent / "models"
#: env options a policy may meet changed: the start, the sensor, the plant's hidden
#: perturbations, the solver's tolerances and the rendering (the benchmark's conditions); every
#: other option defines the problem the policy was made for
CONDITION_OPTIONS = frozenset({"init_noise", "warmup", "start_state", "start_noise", "obs_noise",
                               "observe_phi", "param_jitter", "rtol", "atol", "render_mode",
                               "render_width", "render_height"})
#: the settings (:class:`lce_jump_env.envs.core.EnvSettings`) that define the problem
_PROBLEM = ("task", "control", "decision", "control_dt", "params", "param_ranges",
            "intensity_band", "radius_band", "n_obs_apexes", "max_cycle_time", "action_levels")

# the batch-invariant MLP forward pass: lce_jump_env.control.mlp (imported here from its old place)
from .mlp import ACT_NAMES as _ACT_NAMES, ACT_NONE, mlp_forward, torch_layers  # noqa: E402,F401


# ----------------------------------------------------------------------------------------------
# observation normalisation (data only)
# ----------------------------------------------------------------------------------------------
class ObsNormalizer:
    """``clip((obs - mean) / sqrt(var + eps), -clip, clip)``: SB3 ``VecNormalize``'s observation
    transform, read from a data-only ``vecnormalize.npz``."""

    def __init__(self, mean: np.ndarray, var: np.ndarray, clip: float, eps: float,
                 enabled: bool = True):
        self.mean, self.var = np.asarray(mean, float), np.asarray(var, float)
        self.clip, self.eps, self.enabled = float(clip), float(eps), bool(enabled)
        self.scale = np.sqrt(self.var + self.eps)

    @classmethod
    def load(cls, path: str | Path) -> "ObsNormalizer":
        """From a ``vecnormalize.npz`` (checked by :func:`lce_jump_env.control.normalizer.read_stats`)."""
        from .normalizer import read_stats

        d = read_stats(path)
        return cls(d["obs_mean"], d["obs_var"], float(d["clip_obs"]), float(d["epsilon"]),
                   bool(d["norm_obs"]))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs, np.float64)
        if not self.enabled:
            return o
        return np.clip((o - self.mean) / self.scale, -self.clip, self.clip)


def _obs_normalizer(d: Path, trust_pickle: bool) -> ObsNormalizer | None:
    npz, pkl = d / "vecnormalize.npz", d / "vecnormalize.pkl"
    if npz.is_file():
        return ObsNormalizer.load(npz)
    if pkl.is_file():
        if not trust_pickle:
            raise PermissionError(
                f"{pkl} is a pickle, and loading a pickle runs code from it. Convert a file you "
                f"made yourself with `python -m agents.policies --to-npz {d}` (or pass "
                f"trust_pickle=True / --trust-pickle); never for a folder from someone else")
        import pickle

        with open(pkl, "rb") as f:
            v = pickle.load(f)  # noqa: S301 - the user said they trust this file
        return ObsNormalizer(v.obs_rms.mean, v.obs_rms.var, v.clip_obs, v.epsilon, v.norm_obs)
    return None


# ----------------------------------------------------------------------------------------------
# policies
# ----------------------------------------------------------------------------------------------
class Policy:
    """A controller for one env of ``env_id`` (built with ``gym.make(env_id, **env_kwargs)``).

    ``reset(seed=None, env=None)`` starts an episode (planners need ``env``), ``act(obs, info)``
    returns the action. ``batch(n)`` is the same controller for ``n`` envs of a vector env.
    """

    name: str = "policy"
    needs_simulator: bool = False
    env_id: str = "LCEBalloonJump-v0"
    env_kwargs: dict[str, Any]
    description: str = ""

    def batch(self, n: int) -> Any:
        raise NotImplementedError

    def reset(self, seed: int | None = None, env: Any = None) -> None:
        if env is not None:
            check_env(self, env)
        self._one = self.batch(1)
        if hasattr(self._one, "attach"):
            if env is None:
                raise ValueError(f"{self.name} is a planner: it reads the simulator, so pass the "
                                 f"env it controls: policy.reset(seed=..., env=env)")
            self._one.attach(env)
        self._one.reset([0 if seed is None else int(seed)])

    def act(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        if getattr(self, "_one", None) is None:
            raise RuntimeError(f"{self.name}: call reset() before act()")
        a = self._one.act_batch(np.asarray(obs)[None], [info or {}])
        return np.asarray(a, np.float64).reshape(-1)

    def __repr__(self) -> str:
        kw = f", {self.env_kwargs}" if self.env_kwargs else ""
        return f"<{type(self).__name__} {self.name} on {self.env_id}{kw}>"


class _SB3Batch:
    def __init__(self, pol: "SB3Policy", n: int):
        self.pol, self.n = pol, n

    def reset(self, seeds: Sequence[int]) -> None:
        pass

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        return self.pol.forward(obs)


class SB3Policy(Policy):
    """The deterministic action of a trained SB3 PPO or SAC model (MLP policy), evaluated
    with :func:`mlp_forward` from its weights and ``vecnormalize.npz``. A PPO model of a
    ``Discrete`` action (trained with the env option ``action_levels``) takes its most likely
    level and returns the normalised action of that level."""

    def __init__(self, folder: str | Path, trust_pickle: bool = False):
        import torch
        import yaml

        d = Path(folder)
        zp = d / "model.zip"
        if not zp.is_file():
            raise FileNotFoundError(f"{zp} is missing: not a trained SB3 run folder")
        cfg_p = d / "config.yaml"
        if not cfg_p.is_file():
            raise FileNotFoundError(f"{cfg_p} is missing: the policy's env and architecture are "
                                    f"read from the run's config.yaml (agents.train writes it)")
        rec = yaml.safe_load(cfg_p.read_text()) or {}
        try:
            algo, env_id = rec["algo"], rec["env_id"]
        except KeyError as e:
            raise ValueError(f"{cfg_p}: no {e.args[0]!r} entry") from None
        block = rec.get(env_id, {}) or {}
        try:
            with zipfile.ZipFile(zp) as z:
                state = torch.load(io.BytesIO(z.read("policy.pth")), weights_only=True,
                                   map_location="cpu")
        except (zipfile.BadZipFile, KeyError, RuntimeError, EOFError) as e:
            raise ValueError(f"{zp}: not a readable SB3 model ({type(e).__name__}: {e})") from None
        pk = block.get("policy_kwargs") or {}
        act_name = str(pk.get("activation_fn", "tanh" if algo == "ppo" else "relu"))
        act_name = act_name.split(".")[-1].lower()
        if act_name not in _ACT_NAMES:
            raise ValueError(f"{cfg_p}: activation {pk.get('activation_fn')!r} not supported "
                             f"(expected one of {sorted(_ACT_NAMES)})")
        act = _ACT_NAMES[act_name]
        if algo == "ppo":
            hidden = torch_layers(None, state, "mlp_extractor.policy_net.", act)
            head = [(state["action_net.weight"].double().numpy().copy(),
                     state["action_net.bias"].double().numpy().copy(), ACT_NONE)]
            self.squash = False
        elif algo == "sac":
            hidden = torch_layers(None, state, "actor.latent_pi.", act)
            head = [(state["actor.mu.weight"].double().numpy().copy(),
                     state["actor.mu.bias"].double().numpy().copy(), ACT_NONE)]
            self.squash = True
        else:
            raise ValueError(f"{cfg_p}: algo {algo!r} not supported (ppo or sac)")
        self.layers = hidden + head
        levels = int((block.get("env_kwargs") or {}).get("action_levels") or 0)
        if levels and algo != "ppo":
            raise ValueError(f"{cfg_p}: a discrete action (action_levels) needs ppo, not {algo}")
        #: the band's levels of a categorical policy (trained with ``action_levels``), which it
        #: returns as the normalised actions they stand for (None: a continuous policy)
        self.levels = np.linspace(-1.0, 1.0, levels).astype(np.float32).astype(np.float64) \
            if levels else None
        from .features import wrapper_transform

        self.transform = wrapper_transform(block.get("vec_env_wrapper"))
        self.norm = _obs_normalizer(d, trust_pickle)
        norm_cfg = block.get("normalize")
        wants = bool(norm_cfg) and (not isinstance(norm_cfg, dict) or norm_cfg.get("norm_obs", True))
        if wants and self.norm is None:
            raise FileNotFoundError(f"{d}: the run normalised its observations (config.yaml "
                                    f"'normalize'), but vecnormalize.npz is missing")
        self.name, self.algo, self.folder = f"{algo}", algo, d
        self.env_id = env_id
        # a categorical policy acts with the levels' values on the continuous-action env (the
        # same plant steps, bit for bit), so it runs wherever a continuous policy runs
        self.env_kwargs = {k: v for k, v in (block.get("env_kwargs") or {}).items()
                           if k != "action_levels"}
        meta_p = d / "meta.json"
        meta = json.loads(meta_p.read_text()) if meta_p.is_file() else {}
        self.meta = meta
        self.description = (f"{meta.get('num_timesteps', '?')} steps, "
                            f"{meta.get('wall_seconds_total', float('nan')) / 60:.1f} min")

    def forward(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions of a batch of raw observations (n, obs_dim)."""
        o = np.asarray(obs, np.float32)
        if self.transform is not None:  # the run's vec_env_wrapper, as in training
            o = self.transform(o)
        x = self.norm(o) if self.norm is not None else np.asarray(o, np.float64)
        out = mlp_forward(x, self.layers)
        if self.levels is not None:
            return self.levels[out.argmax(axis=1)][:, None]
        return np.tanh(out) if self.squash else np.clip(out, -1.0, 1.0)

    def batch(self, n: int) -> _SB3Batch:
        return _SB3Batch(self, n)


class PlannerPolicy(Policy):
    """A planner (reads or simulates the simulator): ``factory(n)`` builds its batch
    controller, which the benchmark attaches to the vector env."""

    needs_simulator = True

    def __init__(self, name: str, env_id: str, env_kwargs: dict[str, Any],
                 factory: Callable[[int], Any], description: str = ""):
        self.name, self.env_id, self.env_kwargs = name, env_id, dict(env_kwargs)
        self.factory, self.description = factory, description

    def batch(self, n: int) -> Any:
        return self.factory(n)


class ControllerPolicy(Policy):
    """A controller that acts from observations (and the step's ``info``), one instance per
    env built by ``factory()`` (the classical controllers of :mod:`lce_jump_env.control.controllers`)."""

    def __init__(self, name: str, env_id: str, env_kwargs: dict[str, Any],
                 factory: Callable[[], Any], description: str = ""):
        self.name, self.env_id, self.env_kwargs = name, env_id, dict(env_kwargs)
        self.factory, self.description = factory, description

    def batch(self, n: int) -> Any:
        from .batch import Batch

        return Batch(self.factory, n)


class _QBatch:
    def __init__(self, pol: "QPolicy", n: int):
        self.pol = pol

    def reset(self, seeds: Sequence[int]) -> None:
        pass

    def act_batch(self, obs: np.ndarray, infos: Any = None) -> np.ndarray:
        return self.pol.forward(obs)


class QPolicy(Policy):
    """The greedy policy of a learned action value: ``argmax_a Q(x, a)`` over the levels, ``x``
    the observation's section state (an :mod:`agents.fqi` model folder: ``model.json`` and
    ``best_q.pt``; loading reads data only)."""

    def __init__(self, folder: str | Path, weights: str = "best_q.pt"):
        import torch

        from .qpolicy import q_net

        from .folder import read_model_json

        d = Path(folder)
        mj, model = read_model_json(d, "agents.fqi")
        if model.get("kind") != "fqi":
            raise ValueError(f"{mj}: kind {model.get('kind')!r}, expected 'fqi'")
        wf = d / weights
        if not wf.is_file():
            raise FileNotFoundError(f"{wf} is missing: the run has no finished round")
        self.levels = np.asarray(model["levels"], np.float32).astype(np.float64)
        state = torch.load(wf, weights_only=True, map_location="cpu")
        net = q_net(int(model["hidden"]), self.levels.size, int(model.get("depth", 3)))
        try:
            net.load_state_dict(state)
        except RuntimeError as e:
            raise ValueError(f"{wf} does not fit the network of {mj}: {e}") from None
        self.net = net.eval()
        self.layers = torch_layers(net)
        from .qpolicy import obs_features

        #: the observation's columns of the section state (r max; those of an apex model in
        #: its ``model.json``)
        self.cols = [int(c) for c in model.get("section_columns", SECTION_IDX)]
        if len(self.cols) != 4 or not all(0 <= c < 5 for c in self.cols):
            raise ValueError(f"{mj}: section_columns must be 4 state columns in 0..4, got "
                             f"{model.get('section_columns')!r}")
        #: the observation -> the net's input (its section columns), as ``SB3Policy.transform``
        self.transform = functools.partial(obs_features, cols=self.cols)
        self.model, self.folder = model, d
        self.name = "fqi"
        self.env_id = model["env_id"]
        self.env_kwargs = dict(model.get("env_kwargs") or {})
        meta_p = d / "meta.json"
        self.meta = json.loads(meta_p.read_text()) if meta_p.is_file() else {}
        rounds = self.meta.get("rounds", [])
        best = max(rounds, key=lambda r: r.get("eval", -np.inf)) if rounds else {}
        self.description = (
            f"greedy on a fitted Q of the section state ({self.levels.size} levels), round "
            f"{best.get('round', '?')} of {len(rounds)}, "
            f"{self.meta.get('wall_seconds_total', float('nan')) / 60:.1f} min")

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """``Q(x, a)`` of a batch of observations, (n, levels), row by row in float64."""
        return mlp_forward(self.transform(obs).astype(np.float64), self.layers)

    def forward(self, obs: np.ndarray) -> np.ndarray:
        """The greedy actions of a batch of observations, (n, 1) (the first best on ties)."""
        return self.levels[np.argmax(self.q_values(obs), axis=1)][:, None]

    def batch(self, n: int) -> _QBatch:
        return _QBatch(self, n)


class TablePolicy(Policy):
    """Fitted value iteration's one-step lookahead through a tabulated local-linear model of
    the beat instead of the simulator (an :mod:`agents.tabulate` model folder: ``model.json``,
    ``best_value.pt`` and ``table.npz``; :mod:`lce_jump_env.control.beattable`). It acts from the
    observation alone, row by row; loading reads data only."""

    def __init__(self, folder: str | Path):
        from .beattable import TABLE_FILE, BeatTable
        from .lookahead import FVIController
        from .folder import read_model_json

        d = Path(folder)
        mj, model = read_model_json(d, "agents.tabulate")
        if model.get("kind") != "table":
            raise ValueError(f"{mj}: kind {model.get('kind')!r}, expected 'table'")
        self.table = BeatTable.load(d / model.get("table", TABLE_FILE))
        self.hold_q = float(model.get("hold_q", 1.0))
        sn = model.get("sensor_noise")
        self.sensor_noise = None if sn is None else float(sn)
        self._fvi = FVIController.load(d, hold_q=self.hold_q)
        self.controller = self.batch(1)
        self.model, self.folder = model, d
        self.name = "table"
        self.env_id = model.get("env_id", "LCEBalloonJumpCycle-v0")
        self.env_kwargs = dict(model.get("env_kwargs", {}))
        meta_p = d / "meta.json"
        self.meta = json.loads(meta_p.read_text()) if meta_p.is_file() else {}
        hold = ("the section LQR" if self._fvi.K.ndim == 1 else
                f"the constant a = {self._fvi.hold_action:g} (a stable period-{len(self._fvi.K)} "
                f"orbit)")
        apex = list(self._fvi.cols) == [0, 2, 3, 4]
        filt = ("" if self.sensor_noise is None else
                f"; {'phi' if apex else 'the state'} estimated by a Kalman filter on the "
                f"table's own prediction (sensor noise {self.sensor_noise:g} assumed)")
        if apex:
            filt = f"; at each apex (y, r, rdot, phi), y the (sensed) apex record{filt}"
        self.description = (
            f"fvi's lookahead ({self.table.n_candidates} actions) through a table of the beat "
            f"({len(self.table)} states: exact successors and Jacobians, the nearest one's "
            f"local-linear prediction), round {model.get('table_round', '?')} of "
            f"{len(self.meta.get('rounds', []))}; {hold} where the estimated "
            f"q < {self.hold_q:g}{filt}")

    def forward(self, obs: np.ndarray) -> np.ndarray:
        """The actions of a batch of observations, (n, 1): rows without a filter's memory (one
        call = one step of fresh episodes when the model has a filter; use :meth:`batch` or
        ``reset``/``act`` for episodes)."""
        c = self.batch(len(obs))
        c.reset(list(range(len(obs))))
        return c.act_batch(obs)

    def batch(self, n: int) -> Any:
        """A controller for ``n`` envs (its own filter memory; the table is shared)."""
        from .beattable import TableLookahead

        return TableLookahead(self.table, self._fvi, self.hold_q, self.sensor_noise)


def shipped_models() -> list[str]:
    """The names of the controllers shipped with the package (``load_policy(name)``)."""
    return sorted(d.name for d in MODELS.iterdir() if d.is_dir()) if MODELS.is_dir() else []


def check_env(policy: Policy, env: Any) -> None:
    """Refuse an env that poses another problem than the one ``policy`` was made for: a
    ``ValueError`` that names each setting that differs (options in
    :data:`CONDITION_OPTIONS` may differ)."""
    import gymnasium as gym

    from lce_jump_env.envs.core import EnvSettings

    have = getattr(getattr(env, "unwrapped", env), "settings", None)
    if not isinstance(have, EnvSettings):
        raise ValueError(f"{policy.name} controls the balloon env {policy.env_id}; got "
                         f"{getattr(env, 'spec', None) and env.spec.id or type(env).__name__}, "
                         f"which is not a balloon env")
    kw = {**(gym.spec(policy.env_id).kwargs or {}), **policy.env_kwargs}
    want = EnvSettings.from_kwargs(**{k: v for k, v in kw.items()
                                      if not k.startswith("render")})
    diff = [f"{k}: made for {getattr(want, k)!r}, this env has {getattr(have, k)!r}"
            for k in _PROBLEM if getattr(want, k) != getattr(have, k)]
    if diff:
        kws = f" with {policy.env_kwargs}" if policy.env_kwargs else ""
        raise ValueError(f"{policy.name} was made for gym.make({policy.env_id!r}{kws}), and this "
                         f"env differs in " + "; ".join(diff) + " (make its env with "
                         f"gym.make(policy.env_id, **policy.env_kwargs); the start, the sensor "
                         f"and the plant's perturbations may differ)")


def load_policy(path: str | Path, *, trust_pickle: bool = False) -> Policy:
    """The controller saved in ``path``, or the shipped one of that name
    (:func:`shipped_models`): an :mod:`agents.train` run folder (SB3 PPO/SAC), an
    :mod:`agents.fqi` folder (a fitted Q, a policy), an :mod:`agents.tabulate` folder (a table
    of the beat, a policy) or an :mod:`agents.fvi` folder (a planner). Raises
    ``FileNotFoundError`` naming what is missing."""
    d = Path(path)
    if not d.exists() and len(d.parts) == 1 and (MODELS / d).is_dir():
        d = MODELS / d
    if not d.exists():
        raise FileNotFoundError(f"no model folder {str(d)!r}: expected a folder with model.zip "
                                f"(agents.train) or model.json (agents.fvi), or the name of a "
                                f"shipped one: {', '.join(shipped_models())}")
    if d.is_file():
        d = d.parent
    if (d / "model.zip").is_file():
        return SB3Policy(d, trust_pickle=trust_pickle)
    if (d / "model.json").is_file():
        from .lookahead import FVIController

        from .folder import read_model_json

        _, model = read_model_json(d, "agents.fvi")
        if model.get("kind") == "fqi":  # a fitted Q: a policy that acts from the observation
            return QPolicy(d)
        if model.get("kind") == "table":  # fvi's lookahead through a table: a policy
            return TablePolicy(d)
        env_id = model.get("env_id", "LCEBalloonJumpCycle-v0")
        FVIController.load(d)  # fail here, not at the first episode
        meta = json.loads((d / "meta.json").read_text()) if (d / "meta.json").is_file() else {}
        # the round of best_value.pt: the last of the best evaluations (agents.fvi saves on >=)
        best = max(meta.get("rounds", [{}]),
                   key=lambda r: (r.get("eval_success", -1), r.get("round", -1)))
        desc = (f"one-step lookahead ({model.get('n_candidates', '?')} actions x 1 beat on the "
                f"simulator) on a value from fitted value iteration, round "
                f"{best.get('round', '?')} of {len(meta.get('rounds', []))}, "
                f"{meta.get('wall_seconds_total', float('nan')) / 60:.1f} min")
        return PlannerPolicy("fvi", env_id, dict(model.get("env_kwargs", {})),
                             lambda n: FVIController.load(d), desc)
    raise FileNotFoundError(f"{d}: neither model.zip (agents.train) nor model.json (agents.fvi) "
                            f"is there")
