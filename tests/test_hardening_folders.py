"""Issue 27, round 3: a model folder from someone else is data. Each test backs a row of
docs/hardening.md ("Round 3: untrusted model folders"): a tampered folder is refused at load
with a one-line error that names the problem, before any code from it runs, before anything
large is allocated and before a kernel sees an array."""

from __future__ import annotations

import io
import json
import re
import shutil
import subprocess
import sys
import time
import zipfile
from collections import OrderedDict
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
yaml = pytest.importorskip("yaml")

from lce_jump_env.control import folder as F  # noqa: E402
from lce_jump_env.control.folder import ModelFolderError, read_yaml  # noqa: E402
from lce_jump_env.control.policies import MODELS, load_policy  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


# ---------------------------------------------------------------------------------- helpers
def copy(name: str, tmp_path: Path, to: str | None = None) -> Path:
    d = tmp_path / (to or name)
    shutil.copytree(MODELS / name, d)
    return d


def edit_config(d: Path, fn) -> None:
    rec = read_yaml(d / "config.yaml")
    fn(rec)
    (d / "config.yaml").write_text(yaml.safe_dump(rec, sort_keys=False))


def edit_json(p: Path, **changes) -> None:
    m = json.loads(p.read_text())
    m.update(changes)
    p.write_text(json.dumps(m))


def edit_policy_pth(zp: Path, fn) -> None:
    with zipfile.ZipFile(zp) as z:
        members = {i.filename: z.read(i) for i in z.infolist()}
    state = torch.load(io.BytesIO(members["policy.pth"]), weights_only=True)
    fn(state)
    buf = io.BytesIO()
    torch.save(state, buf)
    members["policy.pth"] = buf.getvalue()
    with zipfile.ZipFile(zp, "w") as z:
        for k, v in members.items():
            z.writestr(k, v)


def edit_pt(p: Path, fn) -> None:
    state = torch.load(p, weights_only=True)
    fn(state)
    torch.save(state, p)


def edit_npz(p: Path, **arrays) -> None:
    with np.load(p) as z:
        d = {k: z[k] for k in z.files}
    d.update(arrays)
    np.savez(p, **d)


def npy_declaring(shape: tuple[int, ...], dtype: str = "<f8") -> bytes:
    """A ``.npy`` member whose header declares ``shape`` and which holds 64 bytes of data."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": False,
                                               "shape": shape})
    return buf.getvalue() + bytes(64)


def replace_member(p: Path, name: str, data: bytes | None = None, zeros: int = 0) -> None:
    """Rewrite the zip ``p`` with member ``name`` replaced by ``data``, or by ``zeros`` bytes
    of zeros (deflated: a small file that inflates to ``zeros``), streamed."""
    with zipfile.ZipFile(p) as z:
        members = {i.filename: z.read(i) for i in z.infolist() if i.filename != name}
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as z:
        for k, v in members.items():
            z.writestr(k, v)
        if data is not None:
            z.writestr(name, data)
        else:
            with z.open(name, "w", force_zip64=True) as f:
                block = bytes(2**20)
                for _ in range(zeros // 2**20):
                    f.write(block)


def one_line(text: str) -> str:
    lines = [x for x in text.strip().splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in text, text
    return lines[0]


# ------------------------------------------------- item 2: env ids that would import a module
@pytest.fixture
def payload(tmp_path, monkeypatch):
    """A module ``h3_payload`` on sys.path that writes a marker file when imported."""
    mod = tmp_path / "pkg"
    mod.mkdir()
    marker = tmp_path / "PAYLOAD_RAN"
    (mod / "h3_payload.py").write_text(
        f"from pathlib import Path\nPath({str(marker)!r}).write_text('ran')\n")
    monkeypatch.syspath_prepend(str(mod))
    sys.modules.pop("h3_payload", None)
    yield "h3_payload:LCEBalloonJump-v0", marker
    sys.modules.pop("h3_payload", None)


def test_module_env_id_in_config_yaml_is_refused_and_never_imported(payload, tmp_path, capsys):
    env_id, marker = payload
    d = copy("ppo_periodic", tmp_path)

    def to_payload(rec):
        rec[env_id] = rec.pop(rec["env_id"])
        rec["env_id"] = env_id

    edit_config(d, to_payload)
    with pytest.raises(ModelFolderError, match="not an env of this package.*'module:' prefix"):
        load_policy(d)
    # agents.evaluate made the env (gym.make imported the module) before the fix
    from agents.evaluate import main

    assert main([str(d), "--episodes", "1", "--out", str(tmp_path / "ev")]) == 2
    line = one_line(capsys.readouterr().err)
    assert "not an env of this package" in line
    assert not marker.exists() and "h3_payload" not in sys.modules
    assert not (tmp_path / "ev").exists()


@pytest.mark.parametrize("name", ["fqi_height_cycle", "fvi_period1_cycle"])
def test_module_env_id_in_model_json_is_refused_and_never_imported(payload, tmp_path, name):
    env_id, marker = payload
    d = copy(name, tmp_path)
    edit_json(d / "model.json", env_id=env_id)
    with pytest.raises(ModelFolderError, match="not an env of this package"):
        load_policy(d)
    assert not marker.exists() and "h3_payload" not in sys.modules


@pytest.mark.parametrize("env_id", ["CartPole-v1", "LCEBalloonJump-v9", 3, None,
                                    "gymnasium.envs.classic_control:CartPole-v1"])
def test_only_this_packages_registered_ids_are_accepted(env_id):
    with pytest.raises(ModelFolderError, match="may name only LCEBalloonJump"):
        F.check_env_id(env_id, "model.json")
    assert F.check_env_id("LCEBalloonJumpCycle-v0", "x") == "LCEBalloonJumpCycle-v0"


# --------------------------------------------- item 3: shapes checked before any kernel runs
def test_a_bias_shorter_than_its_weight_rows_is_refused_at_load(tmp_path):
    d = copy("ppo_periodic", tmp_path)
    edit_policy_pth(d / "model.zip", lambda s: s.__setitem__("action_net.bias",
                                                             s["action_net.bias"][:0]))
    with pytest.raises(ModelFolderError, match=r"layer 2 has weights \(1, 64\) and bias \(0,\)"):
        load_policy(d)
    d2 = copy("ppo_periodic", tmp_path, "hidden")
    edit_policy_pth(d2 / "model.zip", lambda s: s.__setitem__(
        "mlp_extractor.policy_net.0.bias", s["mlp_extractor.policy_net.0.bias"][:3]))
    with pytest.raises(ModelFolderError, match="do not fit"):
        load_policy(d2)


def test_the_network_evaluator_refuses_a_short_bias():
    from lce_jump_env.control.mlp import ACT_TANH, mlp_forward

    W = np.ones((64, 3))
    with pytest.raises(ValueError, match=r"\(out,\) bias, got \(64, 3\) and \(1,\)"):
        mlp_forward(np.ones((2, 3)), [(W, np.zeros(1), ACT_TANH)])


@pytest.mark.parametrize("name", ["fqi_height_cycle", "fvi_period1_cycle"])
def test_weights_of_another_shape_are_refused_before_the_net_is_built(tmp_path, name):
    d = copy(name, tmp_path)
    wf = d / ("best_q.pt" if name.startswith("fqi") else "best_value.pt")
    edit_pt(wf, lambda s: s.__setitem__("2.bias", s["2.bias"][:7]))
    with pytest.raises(ModelFolderError, match="do not fit"):
        load_policy(d)


# ------------------------------------------------------------- item 4: one YAML loader
BOMB = ["algo: ppo", "env_id: LCEBalloonJump-v0", "LCEBalloonJump-v0:", "  policy_kwargs:",
        '    a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]'] + [
    f"    l{i}: &l{i} [" + ", ".join([f"*{'a' if i == 0 else f'l{i - 1}'}"] * 9) + "]"
    for i in range(9)]


def test_alias_bomb_in_a_model_folder_config_is_refused_at_once(tmp_path):
    d = copy("ppo_periodic", tmp_path)
    (d / "config.yaml").write_text("\n".join(BOMB) + "\n")
    t0 = time.perf_counter()
    with pytest.raises(ModelFolderError, match=r"line 5: YAML anchors \(&a\) are not allowed"):
        load_policy(d)
    assert time.perf_counter() - t0 < 1.0


def test_a_python_tag_in_a_model_folder_config_is_refused_not_run(tmp_path):
    d = copy("ppo_periodic", tmp_path)
    marker = tmp_path / "TAG_RAN"
    (d / "config.yaml").write_text(
        (d / "config.yaml").read_text() + f"x: !!python/object/apply:pathlib.Path.touch "
        f"[!!python/object/apply:pathlib.Path [{str(marker)!r}]]\n")
    with pytest.raises(ModelFolderError, match="config.yaml: not valid YAML: could not "
                                               "determine a constructor"):
        load_policy(d)
    assert not marker.exists()


def test_one_yaml_loader_for_every_yaml_the_project_reads():
    pattern = re.compile(r"yaml\.(safe_load|load|full_load|unsafe_load|load_all|safe_load_all)"
                         r"\s*\(|Loader\s*=")
    hits = {}
    for pkg in ("lce_jump_env", "agents"):
        for p in sorted((ROOT / pkg).rglob("*.py")):
            found = [i + 1 for i, line in enumerate(p.read_text().splitlines())
                     if pattern.search(line)]
            if found:
                hits[str(p.relative_to(ROOT))] = found
    assert list(hits) == ["lce_jump_env/control/folder.py"], hits
    assert len(hits["lce_jump_env/control/folder.py"]) == 1
    # the training configs read through the same function
    import agents.lib.config as cfg

    assert cfg.read_yaml is F.read_yaml and not hasattr(cfg, "_NoAliasLoader")


def test_yaml_too_large_is_refused_before_parsing(tmp_path):
    p = tmp_path / "big.yaml"
    with open(p, "w") as f:
        f.write("x: [" + "1, " * (F.MAX_TEXT_BYTES // 3 + 10) + "1]\n")
    with pytest.raises(F.ConfigError, match="MiB, more than the 4 MiB"):
        read_yaml(p)


# ------------------------------------------- item 5: small files that demand huge memory
def test_action_levels_beyond_the_bound_are_refused(tmp_path):
    d = copy("ppo_discrete_height_cycle", tmp_path)
    edit_config(d, lambda r: r[r["env_id"]]["env_kwargs"].__setitem__("action_levels",
                                                                      1_000_000_000))
    t0 = time.perf_counter()
    with pytest.raises(ModelFolderError, match=r"action_levels must be a whole number in "
                                               r"\[0, 1025\], got 1000000000"):
        load_policy(d)
    assert time.perf_counter() - t0 < 5


@pytest.mark.parametrize("change, match", [
    ({"hidden": 4000, "depth": 200}, r"depth must be a whole number in \[1, 16\]"),
    ({"hidden": 10**6}, r"hidden must be a whole number in \[1, 4096\]"),
    ({"hidden": 4000}, "does not fit"),  # within the bounds: the weights' shapes decide
])
def test_declared_architectures_are_bounded_before_building(tmp_path, change, match):
    d = copy("fqi_height_cycle", tmp_path)
    edit_json(d / "model.json", **change)
    t0 = time.perf_counter()
    with pytest.raises(ModelFolderError, match=match):
        load_policy(d)
    assert time.perf_counter() - t0 < 5


def test_a_model_zip_that_inflates_beyond_the_bound_is_refused(tmp_path):
    d = copy("ppo_periodic", tmp_path)
    replace_member(d / "model.zip", "policy.pth", zeros=80 * 2**20)
    assert (d / "model.zip").stat().st_size < 2**20
    with pytest.raises(ModelFolderError, match=r"inflate to 80\.11 MiB, more than the 64 MiB.*refused before inflating"):
        load_policy(d)


def test_a_weights_file_that_inflates_beyond_the_bound_is_refused(tmp_path):
    d = copy("fqi_height_cycle", tmp_path)
    replace_member(d / "best_q.pt", "best_q/data/9", zeros=80 * 2**20)
    with pytest.raises(ModelFolderError, match="best_q.pt: its members would inflate to 80"):
        load_policy(d)


@pytest.mark.parametrize("member, shape, match", [
    ("obs_mean.npy", (10**9,), r"declares \(1000000000,\) float64 \(7629 MiB\)"),
    ("obs_var.npy", None, "inflate to"),
])
def test_a_vecnormalize_npz_that_demands_huge_memory_is_refused(tmp_path, member, shape, match):
    d = copy("ppo_periodic", tmp_path)
    if shape is None:
        replace_member(d / "vecnormalize.npz", member, zeros=2 * 2**20)
    else:
        replace_member(d / "vecnormalize.npz", member, npy_declaring(shape))
    with pytest.raises(ModelFolderError, match=match):
        load_policy(d)


def test_a_table_npz_that_demands_huge_memory_is_refused(tmp_path):
    d = copy("table_period1_apex", tmp_path)
    replace_member(d / "table.npz", "J.npy", npy_declaring((10**7, 21, 4, 4), "<f2"))
    t0 = time.perf_counter()
    with pytest.raises(ModelFolderError, match=r"J declares .* refused before allocating"):
        load_policy(d)
    assert time.perf_counter() - t0 < 8


def test_nested_weights_archive_that_inflates_is_refused(tmp_path):
    # model.zip itself is small, its policy.pth is a small zip that inflates to 80 MiB
    inner = tmp_path / "inner.zip"
    with zipfile.ZipFile(inner, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("archive/data.pkl", b"")
    replace_member(inner, "archive/data/0", zeros=80 * 2**20)
    d = copy("ppo_periodic", tmp_path)
    replace_member(d / "model.zip", "policy.pth", inner.read_bytes())
    with pytest.raises(ModelFolderError, match="policy.pth: its members would inflate to 80"):
        load_policy(d)


def test_an_object_array_in_an_npz_is_refused(tmp_path):
    d = copy("ppo_periodic", tmp_path)
    with np.load(d / "vecnormalize.npz") as z:
        arrays = {k: z[k] for k in z.files}
    arrays["obs_mean"] = np.array([object()] * arrays["obs_mean"].size, dtype=object)
    np.savez(d / "vecnormalize.npz", **arrays)
    with pytest.raises(ModelFolderError, match="obs_mean holds Python objects"):
        load_policy(d)


def test_every_shipped_archive_is_well_inside_its_bound():
    bounds = {"model.zip": F.MAX_ARCHIVE_BYTES, "vecnormalize.npz": F.MAX_STATS_BYTES,
              "table.npz": F.MAX_TABLE_BYTES, "best_q.pt": F.MAX_WEIGHTS_BYTES,
              "best_value.pt": F.MAX_WEIGHTS_BYTES}
    seen = set()
    for d in sorted(p for p in MODELS.iterdir() if p.is_dir()):
        for name, bound in bounds.items():
            if (d / name).is_file():
                with zipfile.ZipFile(d / name) as z:
                    total = sum(i.file_size for i in z.infolist())
                assert total < bound / 4, (d.name, name, total, bound)
                seen.add(name)
        for name in ("config.yaml", "model.json", "meta.json"):
            if (d / name).is_file():
                assert (d / name).stat().st_size < F.MAX_TEXT_BYTES / 4
    assert seen == set(bounds)


# --------------------------------------------- item 6: every number and path read is checked
def test_an_infinite_jacobian_in_a_table_is_refused(tmp_path):
    d = copy("table_period1_apex", tmp_path)
    with np.load(d / "table.npz") as z:
        J = z["J"].copy()
    J[5, 3, 1, 2] = np.inf
    edit_npz(d / "table.npz", J=J)
    with pytest.raises(ModelFolderError, match="J must be finite"):
        load_policy(d)


def test_a_huge_successor_in_a_table_is_refused(tmp_path):
    d = copy("table_period1_apex", tmp_path)
    with np.load(d / "table.npz") as z:
        Fa, ok = z["F"].copy(), z["ok"]
    i, c = np.argwhere(ok)[0]
    Fa[i, c, 0] = 1e30
    edit_npz(d / "table.npz", F=Fa)
    with pytest.raises(ModelFolderError, match=r"section states beyond \+-100"):
        load_policy(d)


@pytest.mark.parametrize("name, file, key", [
    ("fvi_period1_cycle", "best_value.pt", "4.weight"),    # a value net
    ("fqi_height_cycle", "best_q.pt", "6.bias"),           # a Q-net
    ("table_period1_apex", "best_value.pt", "0.weight"),   # the value behind a table
])
def test_nan_in_a_value_or_q_net_is_refused(tmp_path, name, file, key):
    d = copy(name, tmp_path)

    def poison(s):
        s[key].view(-1)[0] = float("nan")

    edit_pt(d / file, poison)
    with pytest.raises(ModelFolderError, match="not finite"):
        load_policy(d)


def test_nan_in_a_sac_actor_is_refused(tmp_path):
    d = copy("sac_periodic", tmp_path)

    def poison(s):
        s["actor.latent_pi.0.weight"][0, 0] = float("inf")

    edit_policy_pth(d / "model.zip", poison)
    with pytest.raises(ModelFolderError, match="layer 0 holds weights that are not finite"):
        load_policy(d)


def test_nan_in_logits_is_refused(tmp_path):
    # a NaN logit made argmax take the first level, always
    d = copy("ppo_discrete_height_cycle", tmp_path)

    def poison(s):
        s["action_net.weight"][3, 0] = float("nan")

    edit_policy_pth(d / "model.zip", poison)
    with pytest.raises(ModelFolderError, match="layer 2 holds weights that are not finite"):
        load_policy(d)


@pytest.mark.parametrize("change, match", [
    ({"n_candidates": 1}, r"n_candidates must be a whole number in \[2, 1025\]"),
    ({"gamma": 1.5}, r"gamma must be a finite number in \(0, 1\]"),
    ({"rho": 0.0}, r"rho must be a finite number in \(0, inf\]"),
    ({"x_star": [1.0, 2.0]}, "x_star must be a section state"),
    ({"K": [1.0, 2.0, 3.0]}, r"K must have shape \(4\)"),
    ({"hold_action": 3.0}, r"hold_action must be a finite number in \[-1, 1\]"),
    ({"section_columns": [0, 2, 3, 4]}, "section_columns .* decision='cycle'"),
    ({"env_kwargs": {"max_episode_steps": 10**12}}, "gym.make's own keywords"),
    ({"env_kwargs": {"decision": "fixed"}}, "an fvi model needs decision='cycle'"),
])
def test_tampered_fvi_numbers_are_refused(tmp_path, change, match):
    d = copy("fvi_period1_cycle", tmp_path)
    edit_json(d / "model.json", **change)
    with pytest.raises(ModelFolderError, match=match):
        load_policy(d)


@pytest.mark.parametrize("change, match", [
    ({"levels": [-1.0, 5.0]}, r"beyond \+-1"),
    ({"levels": [-1.0]}, "levels must be a list of 2 to 1025"),
    ({"env_id": "LCEBalloonJumpHold-v0"}, "config.json 'LCEBalloonJumpCycle-v0'"),
    ({"decision": "apex"}, "decision 'apex', but"),
])
def test_tampered_fqi_values_are_refused(tmp_path, change, match):
    d = copy("fqi_height_cycle", tmp_path)
    edit_json(d / "model.json", **change)
    with pytest.raises(ModelFolderError, match=match):
        load_policy(d)


@pytest.mark.parametrize("change, match", [
    ({"hold_q": -1.0}, r"hold_q must be a finite number in \[0, 1e\+06\]"),
    ({"sensor_noise": -0.1}, r"sensor_noise must be a finite number in \[0, 1\]"),
    ({"n_candidates": 11}, "a table of 21 candidates, but its fvi model has 11"),
])
def test_tampered_table_values_are_refused(tmp_path, change, match):
    d = copy("table_period1_apex", tmp_path)
    edit_json(d / "model.json", **change)
    with pytest.raises(ModelFolderError, match=match):
        load_policy(d)


@pytest.mark.parametrize("field, value, match", [
    ("clip_obs", -1.0, "clip_obs must be > 0"),
    ("epsilon", 0.0, "epsilon must be > 0"),
    ("gamma", 2.0, r"gamma must lie in \(0, 1\]"),
])
def test_a_tampered_normaliser_is_refused(tmp_path, field, value, match):
    d = copy("ppo_periodic", tmp_path)
    arrays = {field: np.float64(value)}
    if field == "epsilon":  # with a zero variance: a division by zero
        with np.load(d / "vecnormalize.npz") as z:
            arrays["obs_var"] = np.zeros_like(z["obs_var"])
    edit_npz(d / "vecnormalize.npz", **arrays)
    with pytest.raises(ModelFolderError, match=match):
        load_policy(d)


@pytest.mark.parametrize("how", ["relative", "absolute", "symlink"])
def test_a_table_path_outside_the_folder_is_refused(tmp_path, how):
    d = copy("table_period1_apex", tmp_path)
    outside = tmp_path / "elsewhere.npz"
    shutil.move(d / "table.npz", outside)
    if how == "symlink":
        (d / "table.npz").symlink_to(outside)
        name = "table.npz"
    else:
        name = "../elsewhere.npz" if how == "relative" else str(outside)
    edit_json(d / "model.json", table=name)
    with pytest.raises(ModelFolderError, match="leads out of the model folder"):
        load_policy(d)


def test_a_config_naming_another_env_of_the_same_dimensions_is_refused(tmp_path):
    # LCEBalloonJumpHeight-v0 observes and acts as LCEBalloonJump-v0 does
    d = copy("ppo_periodic", tmp_path)

    def retarget(rec):
        rec["LCEBalloonJumpHeight-v0"] = rec.pop(rec["env_id"])
        rec["env_id"] = "LCEBalloonJumpHeight-v0"

    edit_config(d, retarget)
    with pytest.raises(ModelFolderError, match="task 'periodic', but LCEBalloonJumpHeight-v0"):
        load_policy(d)
    edit_config(d, lambda r: r.__setitem__("task", "height"))
    with pytest.raises(ModelFolderError, match="meta.json 'LCEBalloonJump-v0'"):
        load_policy(d)


def test_a_config_without_the_block_of_its_env_is_refused(tmp_path):
    d = copy("ppo_period2_cycle", tmp_path)  # its block holds task_kwargs period 2
    edit_config(d, lambda r: r.pop(r["env_id"]))
    with pytest.raises(ModelFolderError, match="no block for its env_id"):
        load_policy(d)


def test_nan_constants_in_model_json_are_refused(tmp_path):
    d = copy("fvi_period1_cycle", tmp_path)
    text = (d / "model.json").read_text()
    (d / "model.json").write_text(re.sub(r'"rho": [^,]+', '"rho": NaN', text))
    with pytest.raises(ModelFolderError, match="NaN is not a JSON number"):
        load_policy(d)


def test_deeply_nested_json_is_refused(tmp_path):
    d = copy("fvi_period1_cycle", tmp_path)
    (d / "model.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ModelFolderError, match="model.json is not valid JSON"):
        load_policy(d)


# ----------------------------------- item 7: one-line errors, no pickle run, benchmark skips
class _Payload:
    def __init__(self, marker: str):
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (Path(self.marker), "ran"))


def test_a_pickle_in_a_weights_file_is_refused_without_suggesting_to_run_it(tmp_path, capsys):
    d = copy("fqi_height_cycle", tmp_path)
    marker = tmp_path / "PICKLE_RAN"
    state = torch.load(d / "best_q.pt", weights_only=True)
    state["0.weight"] = _Payload(str(marker))  # type: ignore[assignment]
    torch.save(state, d / "best_q.pt")
    with pytest.raises(ModelFolderError) as e:
        load_policy(d)
    msg = str(e.value)
    assert "not a file of plain tensor weights" in msg and "never be unpickled" in msg
    assert "weights_only=False" not in msg and "\n" not in msg
    assert not marker.exists()
    from agents.policies import _main

    assert _main([str(d)]) == 2
    err = one_line(capsys.readouterr().err)
    assert "weights_only=False" not in err and not marker.exists()


def _bad_folders(tmp_path: Path) -> dict[str, Path]:
    out = {}
    d = copy("fqi_height_cycle", tmp_path, "keyerror")
    m = json.loads((d / "model.json").read_text())
    del m["levels"]
    (d / "model.json").write_text(json.dumps(m))
    out["keyerror"] = d
    d = copy("ppo_periodic", tmp_path, "noaction")
    edit_policy_pth(d / "model.zip", lambda s: s.pop("action_net.weight"))
    out["noaction"] = d
    d = copy("fvi_period1_cycle", tmp_path, "hidden_str")
    edit_json(d / "model.json", hidden="256")
    out["hidden_str"] = d
    d = copy("ppo_periodic", tmp_path, "listconfig")
    (d / "config.yaml").write_text("- 1\n- 2\n")
    out["listconfig"] = d
    return out


def test_evaluate_prints_one_line_and_exits_2_for_bad_folders(tmp_path, capsys):
    from agents.evaluate import main

    for name, d in _bad_folders(tmp_path).items():
        assert main([str(d), "--episodes", "1", "--out", str(tmp_path / "ev")]) == 2, name
        line = one_line(capsys.readouterr().err)
        assert line.startswith("error: ") and str(d) in line, (name, line)
    assert not (tmp_path / "ev").exists()


def test_the_benchmark_reports_a_bad_folder_and_skips_it(tmp_path):
    from agents.lib.registry import CANNOT_LOAD, controller_for

    models = tmp_path / "models"
    models.mkdir()
    copy("fvi_period1_cycle", models)
    edit_json(models / "fvi_period1_cycle" / "model.json", n_candidates=1)
    copy("ppo_period1_cycle", models)
    edit_config(models / "ppo_period1_cycle",
                lambda r: r.__setitem__("env_id", "h3_payload:LCEBalloonJumpCycle-v0"))
    for name in ("fvi", "fvi_lqr", "ppo"):  # fvi_lqr raised before: the end of the run
        pol, setting, fp = controller_for(name, "period1_cycle", {}, models)
        assert pol is None and setting.startswith(CANNOT_LOAD) and fp == "", (name, setting)
        assert "\n" not in setting


# ------------------------------------------------------------- item 20: RL Zoo run folders
def _zoo_folder(tmp_path: Path, model_name: str) -> Path:
    """``ppo_period1_cycle`` laid out as RL Zoo 2.9 saves a run (``ExperimentManager``: the
    model as ``<env_id>.zip``, ``config.yml`` and ``args.yml`` dumped from OrderedDicts and
    ``vecnormalize.pkl`` in ``<env_id>/``)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import gymnasium as gym

    env_id = "LCEBalloonJumpCycle-v0"
    run = tmp_path / "logs" / "ppo" / f"{env_id}_1"
    params = run / env_id
    params.mkdir(parents=True)
    shutil.copy(MODELS / "ppo_period1_cycle" / "model.zip", run / model_name)
    hp = OrderedDict(sorted({"n_envs": 16, "n_timesteps": 600000, "policy": "MlpPolicy",
                             "policy_kwargs": "dict(net_arch=[64, 64], log_std_init=-0.5)",
                             "normalize": "dict(norm_obs=True, norm_reward=True)"}.items()))
    (params / "config.yml").write_text(yaml.dump(hp))
    args = OrderedDict(sorted({"algo": "ppo", "env": env_id, "env_kwargs": None, "seed": 0,
                               "gym_packages": ["lce_jump_env"]}.items()))
    (params / "args.yml").write_text(yaml.dump(args))
    with np.load(MODELS / "ppo_period1_cycle" / "vecnormalize.npz") as z:
        st = {k: z[k] for k in z.files}
    vn = VecNormalize(DummyVecEnv([lambda: gym.make(env_id)]), clip_obs=float(st["clip_obs"]),
                      epsilon=float(st["epsilon"]))
    vn.obs_rms.mean, vn.obs_rms.var = st["obs_mean"], st["obs_var"]
    vn.save(str(params / "vecnormalize.pkl"))
    return run


@pytest.mark.parametrize("model_name", ["LCEBalloonJumpCycle-v0.zip", "best_model.zip"])
def test_an_rl_zoo_run_folder_loads_and_acts_as_the_same_model(tmp_path, model_name):
    run = _zoo_folder(tmp_path, model_name)
    assert "OrderedDict" in (run / "LCEBalloonJumpCycle-v0" / "config.yml").read_text()
    with pytest.raises(PermissionError, match="vecnormalize.pkl is a pickle.*--to-npz"):
        load_policy(run)
    zoo = load_policy(run, trust_pickle=True)
    ref = load_policy("ppo_period1_cycle")
    assert zoo.env_id == ref.env_id and zoo.env_kwargs == ref.env_kwargs
    assert model_name in zoo.description
    obs = np.random.default_rng(3).normal(0, 1, (64, 10)).astype(np.float32)
    np.testing.assert_array_equal(zoo.forward(obs), ref.forward(obs))
    from agents.policies import _main

    assert _main([str(run), "--to-npz"]) == 0  # your own run: then no trust is needed
    np.testing.assert_array_equal(load_policy(run).forward(obs), ref.forward(obs))


def test_code_in_an_rl_zoo_hyperparameter_is_refused_not_run(tmp_path):
    run = _zoo_folder(tmp_path, "best_model.zip")
    marker = tmp_path / "ZOO_RAN"
    cfg = run / "LCEBalloonJumpCycle-v0" / "config.yml"
    cfg.write_text(cfg.read_text().replace(
        "dict(net_arch=[64, 64], log_std_init=-0.5)",
        f"__import__('pathlib').Path('{marker}').write_text('ran')"))
    with pytest.raises(ModelFolderError, match="is not plain data.*never evaluated"):
        load_policy(run, trust_pickle=True)
    assert not marker.exists()


def test_an_rl_zoo_run_naming_a_payload_package_does_not_import_it(payload, tmp_path):
    # RL Zoo's enjoy imports the args' gym_packages; the loader reads the env id only
    _, marker = payload
    run = _zoo_folder(tmp_path, "best_model.zip")
    args = run / "LCEBalloonJumpCycle-v0" / "args.yml"
    args.write_text(args.read_text().replace("- lce_jump_env", "- h3_payload"))
    assert "h3_payload" in args.read_text()
    assert load_policy(run, trust_pickle=True).env_id == "LCEBalloonJumpCycle-v0"
    assert not marker.exists() and "h3_payload" not in sys.modules


@pytest.mark.slow
def test_a_real_tiny_rl_zoo_run_loads(tmp_path):
    """RL Zoo 2.9 trains 256 steps (about 20 s); its run folder loads as it is."""
    pytest.importorskip("rl_zoo3")
    hp = tmp_path / "hp.yml"
    hp.write_text("LCEBalloonJumpCycle-v0:\n  n_envs: 1\n  n_timesteps: 256\n"
                  "  policy: 'MlpPolicy'\n  n_steps: 64\n  batch_size: 64\n  n_epochs: 1\n"
                  "  normalize: true\n  policy_kwargs: \"dict(net_arch=[8, 8])\"\n")
    r = subprocess.run([sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env",
                        "LCEBalloonJumpCycle-v0", "--gym-packages", "lce_jump_env", "-n", "256",
                        "-conf", str(hp), "-f", str(tmp_path / "logs"), "--eval-freq", "-1",
                        "--seed", "0", "--env-kwargs", "task:'height'"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    run = tmp_path / "logs" / "ppo" / "LCEBalloonJumpCycle-v0_1"
    with pytest.raises(PermissionError, match="pickle"):
        load_policy(run)
    pol = load_policy(run, trust_pickle=True)
    assert (pol.env_id, pol.env_kwargs) == ("LCEBalloonJumpHeightCycle-v0", {})
    assert pol.layers[0][0].shape == (8, 10)
    from agents.evaluate import main

    assert main([str(run), "--episodes", "1", "--trust-pickle",
                 "--out", str(tmp_path / "ev")]) == 0
