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

Loading reads data only, and needs no torch: the network weights from the ``policy.pth`` inside
``model.zip`` with :func:`~lce_jump_env.control.folder.load_weights` (torch's zip format read
into float arrays; any global but a tensor's is refused) and the architecture from the run's ``config.yaml``; the
observation statistics from ``vecnormalize.npz``. SB3's own ``.zip`` loader unpickles parts of
the file, and ``vecnormalize.pkl`` is a pickle: a pickle from someone else is code, so it is
read only with ``trust_pickle=True``. Every file of a folder is read through
:mod:`lce_jump_env.control.folder`, which checks it as untrusted data (env ids, sizes, shapes,
values, paths) and raises a one-line :class:`~lce_jump_env.control.folder.ModelFolderError`.
An RL Zoo run folder (``best_model.zip`` or ``<env_id>.zip``, ``<env_id>/config.yml`` and
``args.yml``) is read too; its hyperparameter strings are parsed as data, never evaluated.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

__all__ = ["Policy", "SB3Policy", "QPolicy", "TablePolicy", "AdaptiveTablePolicy", "HoldScanTablePolicy", "PlannerPolicy", "ControllerPolicy",
           "load_policy", "shipped_models", "check_env", "registered_env", "CONDITION_OPTIONS", "MODELS",
           "ObsNormalizer", "mlp_forward"]

#: the controllers shipped with the package (``load_policy(name)`` finds them by name)
MODELS = Path(__file__).resolve().parent.parent / "models"
#: env options a policy may meet changed: the start, the sensor, the plant's hidden
#: perturbations, the solver's tolerances and the rendering (the benchmark's conditions); every
#: other option defines the problem the policy was made for
CONDITION_OPTIONS = frozenset({"init_noise", "warmup", "start_state", "start_noise", "obs_noise",
                               "observe_phi", "event_jitter", "param_jitter", "drift", "rtol",
                               "atol", "render_mode", "render_width", "render_height"})
#: the options that define the problem (flat names, read from the records of an
#: :class:`lce_jump_env.envs.core.EnvSettings` by its ``option``)
_PROBLEM = ("task", "control", "decision", "control_dt", "params", "param_ranges",
            "intensity_band", "radius_band", "n_obs_apexes", "max_cycle_time", "action_levels",
            "obs_mode")

# the batch-invariant MLP forward pass: lce_jump_env.control.mlp (imported here from its old place)
from .folder import MAX_LEVELS, model_env, section_columns_of  # noqa: E402
from .mlp import ACT_NAMES as _ACT_NAMES  # noqa: E402,F401
from .mlp import ACT_NONE, ACT_SILU, mlp_forward, torch_layers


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


def _obs_normalizer(d: Path, trust_pickle: bool, where: Path | None = None
                   ) -> ObsNormalizer | None:
    npz, pkl = d / "vecnormalize.npz", d / "vecnormalize.pkl"
    if npz.is_file():
        return ObsNormalizer.load(npz)
    if pkl.is_file():
        if not trust_pickle:
            raise PermissionError(
                f"{pkl} is a pickle, and loading a pickle runs code from it. Convert a file you "
                f"made yourself with `python -m agents.policies --to-npz {where or d}` (or pass "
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
        from .folder import (
            MAX_ARCHIVE_BYTES,
            ModelFolderError,
            check_env_id,
            check_env_kwargs,
            check_int,
            check_layers,
            layer_shapes,
            load_weights,
            open_zip,
        )

        d = Path(folder)
        run = _sb3_run(d)
        algo, env_id, block, zp, where = (run["algo"], run["env_id"], run["block"], run["zip"],
                                          run["where"])
        if algo not in ("ppo", "sac"):
            raise ModelFolderError(f"{where}: algo {algo!r} not supported (ppo or sac)")
        check_env_id(env_id, str(where))
        env_kwargs = block.get("env_kwargs") or {}
        settings = check_env_kwargs(env_id, env_kwargs, f"{where}")
        task = run.get("task")  # the config's record of the task it trained on
        if task is not None and task != settings.task.name:
            raise ModelFolderError(f"{where}: task {task!r}, but {env_id} with {env_kwargs} is "
                                   f"the {settings.task.name!r} task: the config was edited; "
                                   f"use the folder as it was trained")
        with open_zip(zp, str(zp), MAX_ARCHIVE_BYTES, "SB3 model") as z:
            try:
                raw = z.read("policy.pth")
            except KeyError:
                raise ModelFolderError(f"{zp}: not a readable SB3 model (no policy.pth in it)"
                                       ) from None
            except Exception as e:  # a damaged member: zlib or CRC errors
                raise ModelFolderError(f"{zp}: not a readable SB3 model ({type(e).__name__}: "
                                       f"{e})") from None
        state = load_weights(raw, f"{zp}:policy.pth", MAX_ARCHIVE_BYTES)
        pk = block.get("policy_kwargs") or {}
        if not isinstance(pk, dict):
            raise ModelFolderError(f"{where}: policy_kwargs must be a mapping, got {pk!r:.80}")
        odd = sorted(k for k in pk if k in ("features_extractor_class", "share_features_extractor")
                     and pk[k] not in (None, True))
        if odd:
            raise ModelFolderError(f"{where}: policy_kwargs {odd} are not supported (an MLP "
                                   f"policy on the observation is read)")
        act_name = str(pk.get("activation_fn", "tanh" if algo == "ppo" else "relu"))
        act_name = act_name.split(".")[-1].lower()
        if act_name not in _ACT_NAMES:
            raise ModelFolderError(f"{where}: activation {pk.get('activation_fn')!r} not "
                                   f"supported (expected one of {sorted(_ACT_NAMES)})")
        act = _ACT_NAMES[act_name]
        hid, out = (("mlp_extractor.policy_net.", "action_net.") if algo == "ppo"
                    else ("actor.latent_pi.", "actor.mu."))
        layer_shapes(state, hid, str(zp))  # every hidden weight with a bias that fits it
        try:
            hidden = torch_layers(None, state, hid, act)
            head = [(np.array(state[out + "weight"], dtype=np.float64),
                     np.array(state[out + "bias"], dtype=np.float64), ACT_NONE)]
        except KeyError as e:
            raise ModelFolderError(f"{zp}: not a {algo} MLP policy (no {e.args[0]} in its "
                                   f"policy.pth)") from None
        self.squash = algo == "sac"
        self.layers = hidden + head
        levels = check_int(env_kwargs.get("action_levels") or 0,
                           f"{where}: env_kwargs.action_levels", 0, MAX_LEVELS)
        if levels == 1:
            raise ModelFolderError(f"{where}: action_levels 1 is no choice (0: continuous, or "
                                   f">= 2 levels)")
        if levels and algo != "ppo":
            raise ModelFolderError(f"{where}: a discrete action (action_levels) needs ppo, not "
                                   f"{algo}")
        #: the band's levels of a categorical policy (trained with ``action_levels``), which it
        #: returns as the normalised actions they stand for (None: a continuous policy)
        self.levels = np.linspace(-1.0, 1.0, levels).astype(np.float32).astype(np.float64) \
            if levels else None
        from .features import wrapper_transform

        try:
            self.transform = wrapper_transform(block.get("vec_env_wrapper"))
        except (TypeError, ValueError) as e:
            raise ModelFolderError(f"{where}: vec_env_wrapper: {e}") from None
        n_in = settings.decision.obs_dim
        if settings.decision.obs_mode != "state":  # trained on the orbit's coordinates, which
            # it computes from the env's own observation as the env did
            if self.transform is not None:
                raise ModelFolderError(f"{where}: obs_mode 'orbit' and a vec_env_wrapper: "
                                       f"not both")
            from lce_jump_env.envs.orbit import orbit_observation

            orbit, full = settings.orbit, settings.decision.obs_mode == "orbit_state"
            self.transform = lambda o: orbit_observation(o, orbit, full)
        if self.transform is not None:
            n_in = self.transform(np.zeros((1, n_in), np.float32)).shape[1]
        check_layers(self.layers, f"{zp}")
        have = (self.layers[0][0].shape[1], self.layers[-1][0].shape[0])
        want = (n_in, levels if levels else settings.actuator.act_dim)
        if have != want:
            raise ModelFolderError(f"{zp}: the network takes {have[0]} inputs and gives "
                                   f"{have[1]} outputs, but {env_id} {env_kwargs or ''} observes "
                                   f"{want[0]} values and takes {want[1]} "
                                   f"{'levels' if levels else 'actions'}: the model was "
                                   f"trained on another env")
        meta = run["meta"]
        for key, val in (("env_id", env_id), ("algo", algo)):
            if key in meta and meta[key] != val:
                raise ModelFolderError(f"{where} names {key} {val!r}, but the run's meta.json "
                                       f"{meta[key]!r}: the folder was edited after training; "
                                       f"use the folder as it was trained")
        self.norm = _obs_normalizer(run["norm_dir"], trust_pickle, d)
        if self.norm is not None and (self.norm.mean.shape != (n_in,)
                                      or self.norm.var.shape != (n_in,)):
            raise ModelFolderError(f"{run['norm_dir']}: observation statistics of shape "
                                   f"{self.norm.mean.shape}, but the network takes {n_in} "
                                   f"inputs")
        norm_cfg = block.get("normalize")
        wants = bool(norm_cfg) and (not isinstance(norm_cfg, dict) or norm_cfg.get("norm_obs", True))
        if wants and self.norm is None:
            raise FileNotFoundError(f"{d}: the run normalised its observations ({where.name} "
                                    f"'normalize'), but vecnormalize.npz is missing")
        self.name, self.algo, self.folder = f"{algo}", algo, d
        self.env_id = env_id
        # a categorical policy acts with the levels' values on the continuous-action env (the
        # same plant steps, bit for bit), so it runs wherever a continuous policy runs
        # and on the env's state observation (``obs_mode``: it makes the orbit's coordinates
        # itself); the ``dense`` reward was the training's, the task is the env's
        self.env_kwargs = {k: v for k, v in env_kwargs.items()
                           if k not in ("action_levels", "obs_mode")}
        tk = {k: v for k, v in (self.env_kwargs.get("task_kwargs") or {}).items() if k != "dense"}
        if tk:
            self.env_kwargs["task_kwargs"] = tk
        else:
            self.env_kwargs.pop("task_kwargs", None)
        self.meta = meta
        steps = meta.get("num_timesteps", "?")
        wall = meta.get("wall_seconds_total")
        wall = float(wall) if isinstance(wall, (int, float)) else float("nan")
        self.description = f"{steps} steps, {wall / 60:.1f} min" + run.get("note", "")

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


def _sb3_run(d: Path) -> dict[str, Any]:
    """Where an SB3 run folder keeps what :class:`SB3Policy` reads, checked: the layout of
    :mod:`agents.train` (``model.zip``, ``config.yaml``, ``vecnormalize.npz``) or of RL Zoo
    (``best_model.zip`` or ``<env_id>.zip``; ``<env_id>/config.yml``, ``<env_id>/args.yml`` and
    ``<env_id>/vecnormalize.pkl``). Every file is read as data (:mod:`.folder`)."""
    from .folder import ModelFolderError, check_env_id, parse_literal, read_meta, read_yaml

    zoo = _zoo_params(d)
    if zoo is None:
        zp = d / "model.zip"
        if not zp.is_file():
            raise FileNotFoundError(f"{zp} is missing: not a trained SB3 run folder")
        cfg_p = d / "config.yaml"
        if not cfg_p.is_file():
            raise FileNotFoundError(f"{cfg_p} is missing: the policy's env and architecture "
                                    f"are read from the run's config.yaml (agents.train writes "
                                    f"it)")
        rec = read_yaml(cfg_p, ModelFolderError)
        if not isinstance(rec, dict):
            raise ModelFolderError(f"{cfg_p}: a mapping expected, got {type(rec).__name__}")
        try:
            algo, env_id = rec["algo"], rec["env_id"]
        except KeyError as e:
            raise ModelFolderError(f"{cfg_p}: no {e.args[0]!r} entry") from None
        check_env_id(env_id, str(cfg_p))  # before anything reads the id
        if not isinstance(rec.get(env_id), dict):
            raise ModelFolderError(f"{cfg_p}: no block for its env_id {env_id!r}: not a "
                                   f"config.yaml of agents.train")
        return {"algo": algo, "env_id": env_id, "block": rec[env_id], "zip": zp,
                "where": cfg_p, "norm_dir": d, "meta": read_meta(d), "task": rec.get("task")}
    params, args, cfg = zoo
    env_id, algo = check_env_id(args.get("env"), str(params / "args.yml")), args.get("algo")
    zips = [d / "best_model.zip", d / f"{env_id}.zip"]
    zp = next((z for z in zips if z.is_file()), None)
    if zp is None:
        raise FileNotFoundError(f"{d}: an RL Zoo run folder without its model (neither "
                                f"best_model.zip nor {env_id}.zip)")
    kw = args.get("env_kwargs") or {}
    hp = {k: parse_literal(v, f"{params / 'config.yml'}: {k}") for k, v in cfg.items()}
    for k in ("env_wrapper", "frame_stack", "vec_env_wrapper"):
        if hp.get(k):
            raise ModelFolderError(f"{params / 'config.yml'}: {k} {hp[k]!r} is not supported "
                                   f"(the policy acts on the env's own observation)")
    if hp.get("env_kwargs"):
        kw = {**parse_literal(hp["env_kwargs"], "env_kwargs"), **kw}
    block = {"env_kwargs": kw, "policy_kwargs": hp.get("policy_kwargs") or {},
             "normalize": hp.get("normalize")}
    return {"algo": algo, "env_id": env_id, "block": block, "zip": zp,
            "where": params / "args.yml", "norm_dir": params, "meta": read_meta(d),
            "note": f" (RL Zoo run, {zp.name})"}


def _zoo_params(d: Path) -> tuple[Path, dict[str, Any], dict[str, Any]] | None:
    """``(params folder, args, hyperparameters)`` of an RL Zoo run folder ``d`` (its
    ``<env_id>/args.yml`` and ``config.yml``), or None when ``d`` is not one."""
    from .folder import ModelFolderError, read_yaml

    if (d / "model.zip").is_file():
        return None
    found = sorted(p.parent for p in d.glob("*/args.yml") if (p.parent / "config.yml").is_file())
    if not found:
        return None
    if len(found) > 1:
        raise ModelFolderError(f"{d}: several RL Zoo parameter folders ({', '.join(p.name for p in found)}); "
                               f"pass a folder of one run")
    params = found[0]
    args, cfg = (read_yaml(params / f, ModelFolderError) for f in ("args.yml", "config.yml"))
    if not isinstance(args, dict) or not isinstance(cfg, dict):
        raise ModelFolderError(f"{params}: args.yml and config.yml must be mappings")
    if args.get("env") != params.name:
        raise ModelFolderError(f"{params / 'args.yml'}: env {args.get('env')!r:.80}, but the "
                               f"folder is {params.name!r}: not an RL Zoo run as it was saved")
    return params, args, cfg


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


def _num(v: Any, default: float) -> float:
    """A number of a training record (``meta.json``), or ``default``."""
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else default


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
        from .folder import (
            MAX_DEPTH,
            MAX_HIDDEN,
            ModelFolderError,
            check_array,
            check_float,
            check_int,
            check_layers,
            folder_file,
            layer_shapes,
            load_weights,
            read_meta,
            read_model_json,
        )
        from .qpolicy import obs_features

        d = Path(folder)
        mj, model = read_model_json(d, "agents.fqi")
        if model.get("kind") != "fqi":
            raise ModelFolderError(f"{mj}: kind {model.get('kind')!r}, expected 'fqi'")
        self.env_id, self.env_kwargs, settings = model_env(model, mj, d)
        wf = folder_file(d, weights, f"{mj}: weights")
        if not wf.is_file():
            raise FileNotFoundError(f"{wf} is missing: the run has no finished round")
        levels = model.get("levels")
        if not isinstance(levels, list) or not 2 <= len(levels) <= MAX_LEVELS:
            raise ModelFolderError(f"{mj}: levels must be a list of 2 to {MAX_LEVELS} actions, "
                                   f"got {str(levels)[:80]}")
        self.levels = np.asarray(check_array(levels, f"{mj}: levels", (None,), 1.0),
                                 np.float32).astype(np.float64)
        hidden = check_int(model.get("hidden"), f"{mj}: hidden", 1, MAX_HIDDEN)
        depth = check_int(model.get("depth", 3), f"{mj}: depth", 1, MAX_DEPTH)
        if "gamma" in model:
            check_float(model["gamma"], f"{mj}: gamma", 0.0, 1.0, open_low=True)
        state = load_weights(wf, str(wf))
        want = [(hidden, 4)] + [(hidden, hidden)] * (depth - 1) + [(self.levels.size, hidden)]
        have = layer_shapes(state, "", str(wf))
        if have != want or len(state) != 2 * len(want):
            raise ModelFolderError(f"{wf} does not fit the network of {mj}: layers (out, in) "
                                   f"{have}, the model declares {want}")
        self._state, self._depth, self._net = state, depth, None
        self.layers = torch_layers(None, state, "", ACT_SILU, last_activation=ACT_NONE)
        check_layers(self.layers, str(wf), n_in=4, n_out=self.levels.size)
        #: the observation's columns of the section state (r max; those of an apex model in
        #: its ``model.json``)
        self.cols = section_columns_of(model, mj, settings)
        #: the observation -> the net's input (its section columns), as ``SB3Policy.transform``
        self.transform = functools.partial(obs_features, cols=self.cols)
        self.model, self.folder = model, d
        self.name = "fqi"
        self.meta = read_meta(d)
        rounds = [r for r in self.meta.get("rounds", []) if isinstance(r, dict)]
        best = max(rounds, key=lambda r: _num(r.get("eval"), -np.inf)) if rounds else {}
        self.description = (
            f"greedy on a fitted Q of the section state ({self.levels.size} levels), round "
            f"{best.get('round', '?')} of {len(rounds)}, "
            f"{_num(self.meta.get('wall_seconds_total'), float('nan')) / 60:.1f} min")

    @property
    def net(self) -> Any:
        """The torch Q network, built from the weights on first use (needs torch; acting with
        :meth:`q_values` does not)."""
        if self._net is None:
            from .folder import state_tensors
            from .qpolicy import q_net

            net = q_net(int(self.model["hidden"]), self.levels.size, self._depth)
            net.load_state_dict(state_tensors(self._state))
            self._net = net.eval()
        return self._net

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
        from .folder import (
            MAX_LEVELS,
            ModelFolderError,
            check_float,
            folder_file,
            read_meta,
            read_model_json,
        )
        from .lookahead import FVIController

        d = Path(folder)
        mj, model = read_model_json(d, "agents.tabulate")
        if model.get("kind") != "table":
            raise ModelFolderError(f"{mj}: kind {model.get('kind')!r}, expected 'table'")
        self.env_id, self.env_kwargs, _ = model_env(model, mj, d, "LCEBalloonJumpCycle-v0")
        self.hold_q = check_float(model.get("hold_q", 1.0), f"{mj}: hold_q", 0.0, 1e6)
        sn = model.get("sensor_noise")
        self.sensor_noise = None if sn is None else check_float(sn, f"{mj}: sensor_noise",
                                                                0.0, 1.0)
        self._fvi = FVIController.load(d, hold_q=self.hold_q)
        self.table = BeatTable.load(folder_file(d, model.get("table", TABLE_FILE), f"{mj}: table"),
                                    n_candidates=self._fvi.cands.size)
        if self.table.n_candidates > MAX_LEVELS:  # pragma: no cover - load refuses it first
            raise ModelFolderError(f"{mj}: too many candidates")
        self.controller = self.batch(1)
        self.model, self.folder = model, d
        self.name = "table"
        self.meta = read_meta(d)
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


class AdaptiveTablePolicy(TablePolicy):
    """A table policy that identifies the plant it is on and aims at the plant's own orbit (an
    :mod:`agents.adapt_table` folder: a table folder whose ``model.json`` has an ``adaptive``
    block; :mod:`lce_jump_env.control.tableadapt`). It acts from the observation alone, row
    by row; loading reads data only, every array checked."""

    def __init__(self, folder: str | Path):
        from .folder import ModelFolderError, read_model_json
        from .tableadapt import N_PARAMS, describe, load_adaptive

        d = Path(folder)
        mj, model = read_model_json(d, "agents.adapt_table")
        self.settings, self.ident, self.orbits, self.jtheta = load_adaptive(d, mj, model)
        super().__init__(d)
        if list(self._fvi.cols) != [0, 2, 3, 4]:
            raise ModelFolderError(f"{mj}: the adaptive table acts on the apex section")
        if self.jtheta.shape != (len(self.table), self.table.n_candidates, 4, N_PARAMS):
            raise ModelFolderError(f"{d}: jtheta {self.jtheta.shape} does not fit the table's "
                                   f"{len(self.table)} rows of {self.table.n_candidates} "
                                   f"candidates")
        self.name = "table_adaptive"
        self.description = describe(self.settings, self.ident, self.orbits, self.table)

    def batch(self, n: int) -> Any:
        """A controller for ``n`` envs (its own memory; the tables are shared)."""
        from .tableadapt import AdaptiveTableLookahead, filter_model_var

        s = self.settings
        return AdaptiveTableLookahead(self.table, self.jtheta, self._fvi, self.ident,
                                      self.orbits, s["jitter"], id_beats=s["id_beats"],
                                      hold_q=s["hold_q"], refine=s["refine"], depth=s["depth"],
                                      sensor_noise=s["sensor_noise"],
                                      model_var=filter_model_var(s["filter_sd"]),
                                      nominal_rms=s["nominal_rms"],
                                      nominal_noise=s["nominal_noise"])


class HoldScanTablePolicy(TablePolicy):
    """A period-2 table policy that lets a plant off the model settle on its own period-2 orbit
    (an :mod:`agents.scan_table` folder: a table folder whose ``model.json`` has a
    ``hold_scan`` block; :mod:`lce_jump_env.control.holdscan`). It acts from the observation
    alone, row by row; loading reads data only, every setting checked."""

    def __init__(self, folder: str | Path):
        from .folder import ModelFolderError, read_model_json
        from .holdscan import check_settings, describe

        d = Path(folder)
        mj, model = read_model_json(d, "agents.scan_table")
        self.settings = check_settings(model.get("hold_scan"), str(mj))
        super().__init__(d)
        if np.asarray(self._fvi.K).ndim != 2:
            raise ModelFolderError(f"{mj}: hold_scan needs a period-2 table (its fvi model "
                                   f"holds a period-1 orbit)")
        self.name = "table_scan"
        self.description = f"{self.description}; {describe(self.settings)}"

    def batch(self, n: int) -> Any:
        """A controller for ``n`` envs (its own memory; the table is shared)."""
        from .holdscan import HoldScanLookahead

        return HoldScanLookahead(self.table, self._fvi, self.hold_q, self.sensor_noise,
                                 **self.settings)

def shipped_models() -> list[str]:
    """The names of the controllers shipped with the package (``load_policy(name)``)."""
    return sorted(d.name for d in MODELS.iterdir() if d.is_dir()) if MODELS.is_dir() else []


def check_env(policy: Policy, env: Any) -> None:
    """Refuse an env that poses another problem than the one ``policy`` was made for: a
    ``ValueError`` that names each setting that differs (options in
    :data:`CONDITION_OPTIONS` may differ)."""
    import gymnasium as gym

    from lce_jump_env.envs.core import EnvSettings

    folder = getattr(policy, "folder", None)
    label = f"{policy.name} ({Path(folder).name})" if folder is not None else policy.name
    have = getattr(getattr(env, "unwrapped", env), "settings", None)
    if not isinstance(have, EnvSettings):
        raise ValueError(f"{label} controls the balloon env {policy.env_id}; got "
                         f"{getattr(env, 'spec', None) and env.spec.id or type(env).__name__}, "
                         f"which is not a balloon env")
    kw = {**(gym.spec(policy.env_id).kwargs or {}), **policy.env_kwargs}
    want = EnvSettings.from_kwargs(**{k: v for k, v in kw.items()
                                      if not k.startswith("render")})
    diff = [f"{k}: made for {want.option(k)!r}, this env has {have.option(k)!r}"
            for k in _PROBLEM if want.option(k) != have.option(k)]
    if diff:
        kws = f" with {policy.env_kwargs}" if policy.env_kwargs else ""
        raise ValueError(f"{label} was made for gym.make({policy.env_id!r}{kws}), and this "
                         f"env differs in " + "; ".join(diff) + " (make its env with "
                         f"gym.make(policy.env_id, **policy.env_kwargs); the start, the sensor "
                         f"and the plant's perturbations may differ)")


def load_policy(path: str | Path, *, trust_pickle: bool = False) -> Policy:
    """The controller saved in ``path``, or the shipped one of that name
    (:func:`shipped_models`): an :mod:`agents.train` run folder (SB3 PPO/SAC), an RL Zoo run
    folder (``best_model.zip`` or ``<env_id>.zip`` with ``<env_id>/config.yml``), an
    :mod:`agents.fqi` folder (a fitted Q, a policy), an :mod:`agents.tabulate` folder (a table
    of the beat, a policy) or an :mod:`agents.fvi` folder (a planner).

    Every file is read as untrusted data (:mod:`lce_jump_env.control.folder`): a folder whose
    contents cannot be used raises a :class:`~lce_jump_env.control.folder.ModelFolderError`
    (a ``ValueError``) with a one-line message; a missing file a ``FileNotFoundError``; a
    pickle without ``trust_pickle`` a ``PermissionError``."""
    from .folder import ModelFolderError

    d = Path(path)
    if not d.exists() and len(d.parts) == 1 and (MODELS / d).is_dir():
        d = MODELS / d
    if not d.exists():
        raise FileNotFoundError(f"no model folder {str(d)!r}: expected a folder with model.zip "
                                f"(agents.train) or model.json (agents.fvi), or the name of a "
                                f"shipped one: {', '.join(shipped_models())}")
    if d.is_file():
        d = d.parent
    try:
        pol = _load(d, trust_pickle)
    except (ModelFolderError, OSError):
        raise
    except ModuleNotFoundError as e:  # an extra not installed: say which, and how
        raise ModuleNotFoundError(
            f"{d}: loading this model needs the module {e.name!r}, which is not installed; "
            f"install the controllers' extra: pip install \"lce_jump_env[control]\" (scipy "
            f"and pyyaml; running a shipped policy needs no torch)", name=e.name) from None
    except Exception as e:  # whatever else a crafted folder provokes: one line, no traceback
        msg = " ".join(str(e).split())[:200]
        raise ModelFolderError(f"{d}: not a usable model folder ({type(e).__name__}: {msg}); "
                               f"use a folder written by this package's scripts") from None
    pol.env_id, pol.env_kwargs = registered_env(pol.env_id, pol.env_kwargs)
    return pol


def registered_env(env_id: str, env_kwargs: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """The same env as ``gym.make(env_id, **env_kwargs)`` named by the registered id that
    says most of it (``("LCEBalloonJumpCycle-v0", {"decision": "apex"})`` is
    ``("LCEBalloonJumpApex-v0", {})``): the id with the most options among those the env has,
    and the same episode length."""
    import gymnasium as gym

    from lce_jump_env.envs.variants import VARIANTS

    have = {**(gym.spec(env_id).kwargs or {}), **env_kwargs}
    steps = gym.spec(env_id).max_episode_steps
    fits = [(len(kw), v) for v, (kw, n) in VARIANTS.items()
            if n == steps and all(k in have and have[k] == x for k, x in kw.items())
            and all(k in kw for k in (gym.spec(env_id).kwargs or {}))]
    if not fits:
        return env_id, dict(env_kwargs)
    best = max(fits)[1]
    kw = VARIANTS[best][0]
    return best, {k: v for k, v in have.items() if k not in kw}


def _load(d: Path, trust_pickle: bool) -> Policy:
    if (d / "model.zip").is_file() or _zoo_params(d) is not None:
        return SB3Policy(d, trust_pickle=trust_pickle)
    if (d / "model.json").is_file():
        from .folder import ModelFolderError, read_meta, read_model_json
        from .lookahead import FVIController

        mj, model = read_model_json(d, "agents.fvi")
        if model.get("kind") == "fqi":  # a fitted Q: a policy that acts from the observation
            return QPolicy(d)
        if model.get("kind") == "table":  # fvi's lookahead through a table: a policy
            if "adaptive" in model:  # one that identifies the plant (agents.adapt_table)
                return AdaptiveTablePolicy(d)
            if "hold_scan" in model:  # one that lets the plant settle (agents.scan_table)
                return HoldScanTablePolicy(d)
            return TablePolicy(d)
        if model.get("kind", "fvi") != "fvi":
            raise ModelFolderError(f"{mj}: kind {model.get('kind')!r:.40}, expected 'fqi', "
                                   f"'table' or none (an fvi model)")
        fv = FVIController.load(d)  # fail here, not at the first episode
        env_id, env_kwargs = fv.env_id, fv.env_kwargs
        meta = read_meta(d)
        # the round of best_value.pt: the last of the best evaluations (agents.fvi saves on >=)
        rounds = [r for r in meta.get("rounds", [{}]) if isinstance(r, dict)] or [{}]
        best = max(rounds, key=lambda r: (_num(r.get("eval_success"), -1),
                                          _num(r.get("round"), -1)))
        desc = (f"one-step lookahead ({fv.cands.size} actions x 1 beat on the "
                f"simulator) on a value from fitted value iteration, round "
                f"{best.get('round', '?')} of {len(meta.get('rounds', []))}, "
                f"{_num(meta.get('wall_seconds_total'), float('nan')) / 60:.1f} min")
        return PlannerPolicy("fvi", env_id, dict(env_kwargs),
                             lambda n: FVIController.load(d), desc)
    raise FileNotFoundError(f"{d}: neither model.zip (agents.train) nor model.json (agents.fvi) "
                            "is there, nor an RL Zoo run (best_model.zip or <env_id>.zip with "
                            "<env_id>/config.yml and args.yml)")
