"""Reading a model folder as untrusted data: the one place where its files are opened and its
numbers, paths and env ids checked, and the errors of a folder or config that cannot be used.

A model folder may come from someone else. Every loader of :mod:`lce_jump_env.control` reads it
through the functions here, which refuse (with a :class:`ModelFolderError` that names the file,
the problem and what to do) before anything else sees the data:

- an env id that is not one of this package's registrations (``"pkg.mod:Env-v0"`` would make
  ``gym.make`` import ``pkg.mod``): :func:`check_env_id`, :func:`check_env_kwargs`;
- YAML with anchors or aliases (an alias bomb), or bigger than :data:`MAX_TEXT_BYTES`:
  :func:`read_yaml`, the project's only YAML reader (``agents.lib.config`` uses it too); JSON
  with ``NaN``/``Infinity``: :func:`read_json`;
- archives that inflate beyond a bound (``model.zip``, a torch ``.pt``, an ``.npz``): the sizes
  are read from the zip's directory and each ``.npy`` header before anything is inflated
  (:func:`open_zip`, :func:`read_npz`, :func:`load_weights`); a weights file that holds
  anything but tensors is refused and never unpickled;
- network layers whose shapes do not chain or whose values are not finite (the numba evaluator
  has no bounds check): :func:`check_layers`; declared architectures beyond
  :data:`MAX_HIDDEN`, :data:`MAX_DEPTH`, :data:`MAX_LEVELS`: :func:`check_int`;
- numbers that are not finite or out of range: :func:`check_float`, :func:`check_array`;
- a file name that leads out of the folder: :func:`folder_file`.
"""

from __future__ import annotations

import json
import math
import pickle
import zipfile
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

__all__ = ["ConfigError", "ModelFolderError", "read_model_json", "read_json", "read_yaml",
           "check_env_id", "check_env_kwargs", "check_int", "check_float", "check_array",
           "check_layers", "folder_file", "parse_literal", "read_meta", "layer_shapes", "model_env", "section_columns_of", "open_zip", "read_npz", "load_weights",
           "state_tensors",
           "MAX_TEXT_BYTES", "MAX_ARCHIVE_BYTES", "MAX_WEIGHTS_BYTES", "MAX_STATS_BYTES",
           "MAX_TABLE_BYTES", "MAX_HIDDEN", "MAX_DEPTH", "MAX_LEVELS", "MAX_NET_PARAMS"]

#: the largest ``config.yaml``, ``model.json`` or ``meta.json`` read (the shipped ones: < 40 kB)
MAX_TEXT_BYTES = 4 * 2**20
#: what a ``model.zip`` may inflate to, all members together (the shipped ones: < 1 MB)
MAX_ARCHIVE_BYTES = 64 * 2**20
#: what a torch weights file (``.pt``, ``.pth``) may inflate to (the shipped ones: 0.53 MB)
MAX_WEIGHTS_BYTES = 64 * 2**20
#: what a ``vecnormalize.npz`` may inflate to (the shipped ones: 2 kB)
MAX_STATS_BYTES = 2**20
#: what a ``table.npz`` may inflate to (the shipped ones: 6.4 and 11.7 MB)
MAX_TABLE_BYTES = 256 * 2**20
#: the widest hidden layer a folder may declare (the shipped nets: 64 to 256)
MAX_HIDDEN = 4096
#: the most hidden layers a folder may declare (the shipped nets: 2 or 3)
MAX_DEPTH = 16
#: the most action levels or candidate actions (the shipped models: 2 to 21)
MAX_LEVELS = 1025
#: the most parameters of a network built from a folder's declaration (the shipped: < 0.2 M)
MAX_NET_PARAMS = 16 * 2**20
#: ``gym.make``'s own keywords, which are not env options and have no place in ``env_kwargs``
_MAKE_KEYWORDS = ("max_episode_steps", "autoreset", "apply_api_compatibility",
                  "disable_env_checker", "render_mode")


class ConfigError(ValueError):
    """A config file, block or model folder that cannot be used (the message says why)."""


class ModelFolderError(ConfigError):
    """A model folder whose contents cannot be used: a missing or malformed entry, a number out
    of range, an unregistered env id, an archive too large, weights that are not plain tensors.
    The message is one line: the file, what is wrong and what to do."""


def _mib(n: int) -> str:
    return f"{n / 2**20:.4g} MiB"


# ----------------------------------------------------------------------------------------------
# text files
# ----------------------------------------------------------------------------------------------
def _read_text(path: Path, error: type[ConfigError], limit: int = MAX_TEXT_BYTES) -> str:
    try:
        size = path.stat().st_size
        if size > limit:
            raise error(f"{path}: {_mib(size)}, more than the {_mib(limit)} a config or model "
                        f"file may hold (folder.MAX_TEXT_BYTES); not a file this package wrote")
        return path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise error(f"{path}: cannot read: {e}") from None


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def read_json(path: str | Path, allow_nan: bool = False) -> Any:
    """The data of the JSON file ``path`` (at most :data:`MAX_TEXT_BYTES`; ``NaN`` and
    ``Infinity`` refused unless ``allow_nan``): a :class:`ModelFolderError` naming the file
    otherwise."""
    path = Path(path)
    text = _read_text(path, ModelFolderError)
    try:
        return json.loads(text, **({} if allow_nan else {"parse_constant": _no_constant}))
    except (ValueError, RecursionError) as e:
        raise ModelFolderError(f"{path} is not valid JSON: {e}") from None


def read_model_json(folder: str | Path, script: str) -> tuple[Path, dict[str, Any]]:
    """``(path, contents)`` of the ``model.json`` of a ``script`` run or model folder; a
    ``FileNotFoundError`` says how to train one, a :class:`ModelFolderError` names broken
    JSON (or a file that is not a JSON object)."""
    d = Path(folder)
    mj = d / "model.json"
    if not mj.is_file():
        raise FileNotFoundError(f"{mj} is missing: not an {script} model folder (train one "
                                f"with python -m {script} --out {d})")
    model = read_json(mj)
    if not isinstance(model, dict):
        raise ModelFolderError(f"{mj}: a JSON object of the model's settings expected, got "
                               f"{type(model).__name__}")
    return mj, model


def read_meta(folder: Path) -> dict[str, Any]:
    """The folder's ``meta.json`` (its training record, for the description; older records
    hold ``NaN``), or ``{}``."""
    p = folder / "meta.json"
    if not p.is_file():
        return {}
    meta = read_json(p, allow_nan=True)
    if not isinstance(meta, dict):
        raise ModelFolderError(f"{p}: a JSON object expected, got {type(meta).__name__}")
    return meta


def _yaml_loader() -> type:
    import yaml

    class NoAliasLoader(yaml.SafeLoader):
        """``yaml.SafeLoader`` that refuses anchors and aliases.

        An alias expands to the whole node it names, so a few lines of nested aliases ("billion
        laughs") become billions of nodes once a reader walks them. No config needs them, and
        refusing them at parse time costs nothing.
        """

        def compose_node(self, parent, index):  # noqa: D102 (PyYAML hook)
            if self.check_event(yaml.AliasEvent):
                event = self.peek_event()
                raise ConfigError(f"line {event.start_mark.line + 1}: YAML aliases "
                                  f"(*{event.anchor}) are not allowed in a config; write the "
                                  f"values out")
            event = self.peek_event()
            if getattr(event, "anchor", None) is not None:
                raise ConfigError(f"line {event.start_mark.line + 1}: YAML anchors "
                                  f"(&{event.anchor}) are not allowed in a config; write the "
                                  f"values out")
            return super().compose_node(parent, index)

    def ordered_dict(loader: Any, node: Any) -> dict[str, Any]:
        # RL Zoo writes its config.yml and args.yml with yaml.dump of an OrderedDict: read
        # that one tag as the list of pairs it holds (data; nothing is imported or called)
        pairs = loader.construct_sequence(node.value[0], deep=True) if (
            isinstance(node, yaml.SequenceNode) and len(node.value) == 1) else None
        if not isinstance(pairs, list) or not all(
                isinstance(p, list) and len(p) == 2 and isinstance(p[0], str) for p in pairs):
            raise ConfigError(f"line {node.start_mark.line + 1}: an OrderedDict must be a list "
                              f"of [key, value] pairs")
        return dict(pairs)

    NoAliasLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
                                  ordered_dict)
    return NoAliasLoader


_LOADER: type | None = None


def read_yaml(path: str | Path, error: type[ConfigError] = ConfigError) -> Any:
    """The data of the YAML file ``path``, read safely: no Python objects, no anchors or
    aliases, at most :data:`MAX_TEXT_BYTES` (``error``, a :class:`ConfigError`, naming the
    file and line otherwise). The project's only YAML reader."""
    global _LOADER
    import yaml

    path = Path(path)
    text = _read_text(path, error)
    if _LOADER is None:
        _LOADER = _yaml_loader()
    try:
        return yaml.load(text, Loader=_LOADER)  # noqa: S506 - a SafeLoader without aliases
    except ConfigError as e:
        raise error(f"{path}: {e}") from None
    except yaml.YAMLError as e:
        raise error(f"{path}: not valid YAML: {' '.join(str(e).split())}") from None
    except RecursionError:
        raise error(f"{path}: nested too deeply to be a config") from None


def parse_literal(text: Any, where: str) -> Any:
    """The value of an RL Zoo hyperparameter string such as ``"dict(net_arch=[64, 64],
    activation_fn=nn.ReLU)"``, read as data: numbers, strings, lists, mappings, ``dict(...)``
    of keywords and dotted names (kept as their text, e.g. ``"nn.ReLU"``). The Zoo evaluates
    these strings; here anything else (a call, an operator, a lambda) is refused, never run."""
    import ast

    if not isinstance(text, str):
        return text
    if len(text) > 10_000:
        raise ModelFolderError(f"{where}: a hyperparameter of {len(text)} characters; refused")
    try:
        tree = ast.parse(text, mode="eval").body
    except (SyntaxError, ValueError, RecursionError):
        return text  # a plain string value, such as "auto"

    def value(n: Any) -> Any:
        if isinstance(n, ast.Constant) and isinstance(n.value, (int, float, str, bool, type(None))):
            return n.value
        if isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.USub) and isinstance(
                n.operand, ast.Constant) and isinstance(n.operand.value, (int, float)):
            return -n.operand.value
        if isinstance(n, (ast.List, ast.Tuple)):
            return [value(x) for x in n.elts]
        if isinstance(n, ast.Dict) and all(isinstance(k, ast.Constant) and isinstance(k.value, str)
                                           for k in n.keys):
            return {k.value: value(v) for k, v in zip(n.keys, n.values)}
        if (isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "dict"
                and not n.args and all(k.arg for k in n.keywords)):
            return {k.arg: value(k.value) for k in n.keywords}
        if isinstance(n, ast.Attribute) or (isinstance(n, ast.Name) and n.id not in ("dict",)):
            return ast.unparse(n)
        raise ModelFolderError(f"{where}: {text!r:.100} is not plain data (numbers, lists, "
                               f"dict(...), names); a model folder is read, never evaluated")

    return value(tree)


# ----------------------------------------------------------------------------------------------
# env ids and options
# ----------------------------------------------------------------------------------------------
def registered_ids() -> list[str]:
    """The env ids this package registers (entry points in ``lce_jump_env.``; the package's
    ``__init__``, imported before this module, registers them)."""
    import gymnasium as gym

    return sorted(k for k, s in gym.registry.items()
                  if isinstance(s.entry_point, str) and s.entry_point.startswith("lce_jump_env."))


def check_env_id(env_id: Any, where: str) -> str:
    """``env_id`` if it is one of this package's registered env ids, else a
    :class:`ModelFolderError`. Read from the registry's table only: ``gym.spec`` and
    ``gym.make`` import the module of a ``"module:Env-v0"`` id, which would run its code."""
    if not isinstance(env_id, str) or ":" in env_id or env_id not in registered_ids():
        shown = repr(env_id) if len(repr(env_id)) < 80 else repr(env_id)[:77] + "..."
        why = (" (a 'module:' prefix would import that module: refused)"
               if isinstance(env_id, str) and ":" in env_id else "")
        raise ModelFolderError(f"{where}: env_id {shown} is not an env of this package{why}; a "
                               f"model folder may name only {', '.join(registered_ids())}")
    return env_id


def _jsonable(v: Any) -> bool:
    if v is None or isinstance(v, (bool, str)):
        return True
    if isinstance(v, (int, float)):
        return math.isfinite(v)
    if isinstance(v, list):
        return all(_jsonable(x) for x in v)
    if isinstance(v, dict):
        return all(isinstance(k, str) and _jsonable(x) for k, x in v.items())
    return False


def check_env_kwargs(env_id: str, kw: Any, where: str) -> Any:
    """The :class:`~lce_jump_env.envs.core.EnvSettings` of ``env_id`` with ``kw`` (a folder's
    ``env_kwargs``) if ``kw`` is a mapping of env options (finite JSON values) that makes valid
    settings on top of the registration, with ``action_levels`` at most :data:`MAX_LEVELS`; a
    :class:`ModelFolderError` otherwise."""
    import gymnasium as gym

    from lce_jump_env.envs.core import EnvSettings

    if kw is None:
        kw = {}
    if not isinstance(kw, dict) or not _jsonable(kw):
        raise ModelFolderError(f"{where}: env_kwargs must be a mapping of env options (names to "
                               f"finite numbers, strings, lists, mappings), got {kw!r:.80}")
    bad = sorted(k for k in kw if k in _MAKE_KEYWORDS)
    if bad:
        raise ModelFolderError(f"{where}: env_kwargs {bad} are gym.make's own keywords, not env "
                               f"options; a model folder does not set them")
    if "action_levels" in kw:
        check_int(kw["action_levels"], f"{where}: env_kwargs.action_levels", 0, MAX_LEVELS)
    full = {**(gym.registry[env_id].kwargs or {}), **kw}
    try:
        return EnvSettings.from_kwargs(**{k: v for k, v in full.items()
                                          if not k.startswith("render")})
    except (TypeError, ValueError) as e:
        raise ModelFolderError(f"{where}: env_kwargs {kw} do not make a {env_id} env: "
                               f"{' '.join(str(e).split())}") from None


def model_env(model: dict[str, Any], mj: Path, d: Path,
               default: str | None = None) -> tuple[str, dict[str, Any], Any]:
    """``(env_id, env_kwargs, settings)`` of a ``model.json``, checked: a registered env id of
    this package (no ``module:`` prefix), env options that make valid settings, and the same
    env id as the run's ``config.json`` and ``meta.json`` where they name one."""
    env_id = check_env_id(model.get("env_id", default), str(mj))
    kw = model.get("env_kwargs") or {}
    settings = check_env_kwargs(env_id, kw, f"{mj}")
    cfg = read_json(d / "config.json") if (d / "config.json").is_file() else {}
    for name, rec in (("config.json", cfg), ("meta.json", read_meta(d))):
        if isinstance(rec, dict) and "env_id" in rec and rec["env_id"] != env_id:
            raise ModelFolderError(f"{mj} names env_id {env_id!r}, but the run's {name} "
                                   f"{rec['env_id']!r:.80}: the folder was edited after "
                                   f"training; use the folder as it was trained")
    decision = model.get("decision")
    if decision is not None and decision != settings.decision.mode:
        raise ModelFolderError(f"{mj}: decision {decision!r}, but {env_id} with {kw} decides "
                               f"{settings.decision.mode!r}")
    return env_id, dict(kw), settings


def section_columns_of(model: dict[str, Any], mj: Path, settings: Any) -> list[int]:
    """The ``section_columns`` of a ``model.json`` (the r-max ones by default): 4 state
    columns, those of the env's decision mode when it has a section."""
    from lce_jump_env.plant import SECTION_COLUMNS, SECTION_IDX

    cols = model.get("section_columns", list(SECTION_IDX))
    if not (isinstance(cols, list) and len(cols) == 4 and all(
            isinstance(c, int) and not isinstance(c, bool) and 0 <= c < 5 for c in cols)):
        raise ModelFolderError(f"{mj}: section_columns must be 4 state columns in 0..4, got "
                               f"{str(cols)[:80]}")
    want = SECTION_COLUMNS.get(settings.decision.mode)
    if want is not None and tuple(cols) != tuple(want[0]):
        raise ModelFolderError(f"{mj}: section_columns {cols}, but its env decides at "
                               f"decision={settings.decision.mode!r}, whose section columns are "
                               f"{list(want[0])}")
    return [int(c) for c in cols]


# ----------------------------------------------------------------------------------------------
# numbers, arrays, layers, paths
# ----------------------------------------------------------------------------------------------
def check_int(v: Any, where: str, low: int, high: int) -> int:
    """``v`` as an int if it is a whole number in ``[low, high]``; a :class:`ModelFolderError`
    that names the bound otherwise."""
    ok = (isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))) or (
        isinstance(v, (float, np.floating)) and math.isfinite(v) and v == int(v))
    if not ok or not low <= int(v) <= high:
        raise ModelFolderError(f"{where} must be a whole number in [{low}, {high}], got {v!r}")
    return int(v)


def check_float(v: Any, where: str, low: float = -math.inf, high: float = math.inf, *,
                open_low: bool = False) -> float:
    """``v`` as a float if it is a finite number in ``[low, high]`` (``(low, high]`` with
    ``open_low``); a :class:`ModelFolderError` otherwise."""
    num = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
    x = float(v) if num else math.nan
    if not (math.isfinite(x) and (x > low if open_low else x >= low) and x <= high):
        rng = f"{'(' if open_low else '['}{low:g}, {high:g}]"
        raise ModelFolderError(f"{where} must be a finite number in {rng}, got {v!r}")
    return x


def check_array(v: Any, where: str, shape: Sequence[int | None] | None = None,
                bound: float = math.inf) -> np.ndarray:
    """``v`` as a float64 array of ``shape`` (``None``: any length on that axis) with finite
    values of magnitude at most ``bound``; a :class:`ModelFolderError` otherwise."""
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ModelFolderError(f"{where} must be an array of numbers, got {v!r:.80}") from None
    if shape is not None and (a.ndim != len(shape) or any(
            s is not None and n != s for n, s in zip(a.shape, shape))):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise ModelFolderError(f"{where} must have shape {want}, has {a.shape}")
    if not np.isfinite(a).all():
        raise ModelFolderError(f"{where} holds values that are not finite (NaN or inf)")
    if a.size and np.abs(a).max() > bound:
        raise ModelFolderError(f"{where} holds values beyond +-{bound:g} ({np.abs(a).max():.3g})")
    return a


def check_layers(layers: Sequence[tuple[np.ndarray, np.ndarray, int]], where: str,
                 n_in: int | None = None, n_out: int | None = None) -> None:
    """Refuse (:class:`ModelFolderError`) network layers ``(W, b, activation)`` that the numba
    evaluator (:func:`lce_jump_env.control.mlp.mlp_forward`, no bounds check) must not see: a
    ``W`` that is not 2-D, a ``b`` not of ``W``'s rows, layers that do not chain, other input
    or output sizes than ``n_in`` and ``n_out``, or values that are not finite."""
    if not layers:
        raise ModelFolderError(f"{where}: the network has no layers")
    width = n_in
    for i, (W, b, act) in enumerate(layers):
        W, b = np.asarray(W), np.asarray(b)
        if W.ndim != 2 or b.ndim != 1 or b.shape[0] != W.shape[0] or 0 in W.shape:
            raise ModelFolderError(f"{where}: layer {i} has weights {W.shape} and bias "
                                   f"{b.shape}; a layer needs (out, in) weights and an (out,) "
                                   f"bias: the file is damaged or not of this architecture")
        if width is not None and W.shape[1] != width:
            raise ModelFolderError(f"{where}: layer {i} takes {W.shape[1]} inputs, but "
                                   f"{'the input has' if i == 0 else 'the layer before gives'} "
                                   f"{width}")
        if not (np.isfinite(W).all() and np.isfinite(b).all()):
            raise ModelFolderError(f"{where}: layer {i} holds weights that are not finite (NaN "
                                   f"or inf): the file is damaged; retrain or fetch it again")
        if not isinstance(act, (int, np.integer)) or not 0 <= int(act) <= 3:
            raise ModelFolderError(f"{where}: layer {i} has an unknown activation {act!r}")
        width = W.shape[0]
    if n_out is not None and width != n_out:
        raise ModelFolderError(f"{where}: the network gives {width} outputs, {n_out} expected")


def folder_file(folder: Path, name: Any, where: str) -> Path:
    """The file ``name`` of ``folder``: a plain name (or relative path) that stays inside the
    folder, symbolic links resolved; a :class:`ModelFolderError` otherwise."""
    if not isinstance(name, str) or not name or "\x00" in name:
        raise ModelFolderError(f"{where}: a file name in the folder expected, got {name!r}")
    root = folder.resolve()
    p = (folder / name).resolve()
    if Path(name).is_absolute() or (p != root and root not in p.parents):
        raise ModelFolderError(f"{where}: {name!r} leads out of the model folder {folder}; a "
                               f"model folder may name only its own files")
    return p


# ----------------------------------------------------------------------------------------------
# archives: bounded before inflating
# ----------------------------------------------------------------------------------------------
def open_zip(src: str | Path | bytes, what: str, limit: int, kind: str = "zip archive"
             ) -> zipfile.ZipFile:
    """The zip archive ``src`` (a path or its bytes), refused unless its directory declares at
    most ``limit`` inflated bytes in all (Python's zip reader never inflates a member past its
    declared size, so the directory bounds the memory)."""
    import io

    try:
        z = zipfile.ZipFile(io.BytesIO(src) if isinstance(src, bytes) else src)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as e:
        raise ModelFolderError(f"{what}: not a readable {kind} ({type(e).__name__}: {e})"
                               ) from None
    total = sum(i.file_size for i in z.infolist())
    if total > limit:
        z.close()
        raise ModelFolderError(f"{what}: its members would inflate to {_mib(total)}, more than "
                               f"the {_mib(limit)} allowed for this file; not a file this "
                               f"package wrote: refused before inflating")
    return z


def read_npz(path: str | Path, what: str, limit: int,
             keys: Iterable[str] | None = None) -> dict[str, np.ndarray]:
    """The arrays of the ``.npz`` ``path``, read without pickles: the zip directory's sizes and
    each member's ``.npy`` header (its shape and dtype) are checked against ``limit`` before
    any array is allocated; ``keys`` (when given) must all be there."""
    from numpy.lib import format as npf

    path = Path(path)
    z = open_zip(path, what, limit)
    out: dict[str, np.ndarray] = {}
    try:
        with z:
            for info in z.infolist():
                name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
                with z.open(info) as f:
                    version = npf.read_magic(f)
                    if version == (1, 0):
                        shape, fortran, dtype = npf.read_array_header_1_0(f)
                    else:
                        shape, fortran, dtype = npf.read_array_header_2_0(f)
                    if dtype.hasobject:
                        raise ModelFolderError(f"{what}: {name} holds Python objects (a "
                                               f"pickle); only numbers are read")
                    nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
                    if nbytes > info.file_size or nbytes > limit:
                        raise ModelFolderError(
                            f"{what}: {name} declares {shape} {dtype} ({_mib(nbytes)}), more "
                            f"than its {_mib(info.file_size)} in the archive or the "
                            f"{_mib(limit)} allowed; refused before allocating")
                with z.open(info) as f:
                    out[name] = npf.read_array(f, allow_pickle=False)
    except ModelFolderError:
        raise
    except Exception as e:  # a garbled member: zlib, CRC, header errors
        raise ModelFolderError(f"{what}: not a readable .npz ({type(e).__name__}: "
                               f"{' '.join(str(e).split())})") from None
    missing = [k for k in (keys or ()) if k not in out]
    if missing:
        raise ModelFolderError(f"{what}: lacks the arrays {missing} (has {sorted(out)})")
    return out


#: the dtypes of the storages a weights file may hold (torch's storage class names)
_STORAGES = {"FloatStorage": np.float32, "DoubleStorage": np.float64, "HalfStorage": np.float16}


class _WeightsUnpickler(pickle.Unpickler):
    """The unpickler of a torch state dict file's ``data.pkl`` that builds nothing but what a
    state dict of tensors is made of: an ``OrderedDict``, and tensors (as numpy arrays) of the
    storages in the zip. Any other global (a class, a function) is refused before it is looked
    up, so the file's pickle never runs code: this is what ``torch.load(weights_only=True)``
    allows, without torch."""

    def __init__(self, data: bytes, storage: Any, what: str):
        import io

        super().__init__(io.BytesIO(data))
        self._storage, self._what = storage, what

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) == ("collections", "OrderedDict"):
            import collections

            return collections.OrderedDict
        if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
            return _rebuild_tensor
        if module == "torch" and name in _STORAGES:
            return _STORAGES[name]
        raise pickle.UnpicklingError(f"global {module}.{name} is not part of a state dict of "
                                     f"tensors")

    def persistent_load(self, pid: Any) -> np.ndarray:
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"
                and pid[1] in _STORAGES.values() and isinstance(pid[2], str)
                and isinstance(pid[4], int)):
            raise pickle.UnpicklingError(f"unexpected persistent id {str(pid)[:60]}")
        return self._storage(pid[2], np.dtype(pid[1]), pid[4])


def _rebuild_tensor(storage: np.ndarray, offset: int, size: tuple, stride: tuple,
                    requires_grad: bool = False, hooks: Any = None, *rest: Any) -> np.ndarray:
    """torch's ``_rebuild_tensor_v2`` for a storage read as a 1-D numpy array: the
    ``size``/``stride`` view from ``offset`` (each index checked to lie in the storage),
    copied."""
    if not (isinstance(storage, np.ndarray) and isinstance(offset, int)
            and isinstance(size, tuple) and isinstance(stride, tuple)
            and len(size) == len(stride)
            and all(isinstance(x, int) and x >= 0 for x in size + stride)):
        raise pickle.UnpicklingError("a tensor's size or stride is not a tuple of counts")
    last = offset + sum((n - 1) * st for n, st in zip(size, stride)) if all(size) else offset - 1
    if offset < 0 or last >= storage.size:
        raise pickle.UnpicklingError(f"a tensor of size {size} at offset {offset} reaches past "
                                     f"its storage of {storage.size}")
    it = storage.itemsize
    view = np.lib.stride_tricks.as_strided(storage[offset:] if storage.size else storage, size,
                                           tuple(st * it for st in stride), writeable=False)
    return np.array(view)


def load_weights(src: str | Path | bytes, what: str, limit: int = MAX_WEIGHTS_BYTES
                 ) -> dict[str, np.ndarray]:
    """The tensors of a torch state dict file (a path or its bytes: torch's zip format, as
    ``torch.save`` writes it), as numpy arrays, read without torch: the zip directory bounded by
    ``limit``, the pickle read by an unpickler that builds only an ``OrderedDict`` of tensors
    from the zip's storages. A file that holds anything but floating-point tensors, or is not
    torch's zip format, is refused (its pickle is never run)."""
    z = open_zip(src, what, limit, "torch weights file")
    with z:
        names = z.namelist()
        pkl = [n for n in names if n.endswith("/data.pkl") and n.count("/") == 1]
        if len(pkl) != 1:
            raise ModelFolderError(
                f"{what}: not a file of plain tensor weights (no single data.pkl in its zip); "
                f"it is refused: ask for its state dict saved with torch.save, or retrain")
        prefix = pkl[0][: -len("data.pkl")]
        order = z.read(prefix + "byteorder").decode().strip() if (
            prefix + "byteorder") in names else "little"
        if order not in ("little", "big"):
            raise ModelFolderError(f"{what}: byte order {order[:20]!r} is neither little nor big")

        def storage(key: str, dtype: np.dtype, numel: int) -> np.ndarray:
            name = f"{prefix}data/{key}"
            if name not in names:
                raise pickle.UnpicklingError(f"its storage {key[:20]!r} is missing")
            raw = z.read(name)
            if len(raw) != numel * dtype.itemsize:
                raise pickle.UnpicklingError(f"its storage {key!r} holds {len(raw)} bytes, not "
                                             f"{numel} numbers of {dtype}")
            return np.frombuffer(raw, dtype.newbyteorder("<" if order == "little" else ">"))

        try:
            state = _WeightsUnpickler(z.read(pkl[0]), storage, what).load()
        except Exception as e:  # UnpicklingError, EOFError, ... from a crafted file
            first = " ".join(str(e).split())
            raise ModelFolderError(
                f"{what}: not a file of plain tensor weights ({type(e).__name__}"
                f"{': ' + first[:120] if first else ''}); it is refused, and a weights file "
                f"from someone else must never be unpickled: ask for its state dict saved with "
                f"torch.save, or retrain") from None
    if not isinstance(state, dict) or not all(
            isinstance(k, str) and isinstance(v, np.ndarray) for k, v in state.items()):
        raise ModelFolderError(f"{what}: a state dict of named tensors expected, got "
                               f"{type(state).__name__}")
    return {k: v.astype(v.dtype.newbyteorder("="), copy=False) for k, v in state.items()}


def state_tensors(state: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """The arrays of :func:`load_weights` as torch tensors (for ``load_state_dict``; needs
    torch, which acting with a loaded policy does not)."""
    import torch

    return {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in state.items()}


def layer_shapes(state: Mapping[str, Any], prefix: str, where: str) -> list[tuple[int, int]]:
    """The ``(out, in)`` of the Linear layers ``prefix<i>.weight``/``.bias`` of a state dict
    (a :class:`ModelFolderError` when a bias is missing or does not fit its weight)."""
    idx = sorted({k[len(prefix):].split(".")[0] for k in state
                  if k.startswith(prefix) and k.endswith(".weight")})
    if not all(i.isdigit() for i in idx):
        raise ModelFolderError(f"{where}: unexpected entries {prefix}{idx} in the weights")
    out = []
    for i in sorted(idx, key=int):
        W, b = state[f"{prefix}{i}.weight"], state.get(f"{prefix}{i}.bias")
        if b is None or W.ndim != 2 or b.ndim != 1 or b.shape[0] != W.shape[0]:
            raise ModelFolderError(f"{where}: layer {prefix}{i} has weights "
                                   f"{tuple(W.shape)} and bias "
                                   f"{None if b is None else tuple(b.shape)}: they do not fit")
        out.append((int(W.shape[0]), int(W.shape[1])))
    return out
