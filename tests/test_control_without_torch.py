"""The shipped controllers run with the core install and the ``control`` extra (scipy, pyyaml):
no torch and no Stable-Baselines3. Their weights are read by
:func:`lce_jump_env.control.folder.load_weights`, a reader of torch's zip format that builds
nothing but arrays."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from lce_jump_env.control.folder import ModelFolderError, load_weights

torch = pytest.importorskip("torch")

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "lce_jump_env" / "models"

# the first actions of every shipped model on one episode's start, printed as JSON
_ACTIONS = """
import json, sys
import gymnasium as gym
import numpy as np
import lce_jump_env
out = {}
for name in lce_jump_env.shipped_models():
    pol = lce_jump_env.load_policy(name)
    env = gym.make(pol.env_id, **pol.env_kwargs)
    obs, info = env.reset(seed=3)
    pol.reset(seed=3, env=env)
    acts = []
    for _ in range(3):
        a = np.asarray(pol.act(obs, info), dtype=np.float64).ravel()
        acts.append(a.tolist())
        obs, _, term, trunc, info = env.step(a.astype(env.action_space.dtype))
    out[name] = acts
json.dump({"actions": out, "torch": sys.modules.get("torch") is not None,
           "sb3": sys.modules.get("stable_baselines3") is not None}, sys.stdout)
"""
# torch and SB3 made unimportable, as in an install without the train extra
_BLOCK = "import sys\nsys.modules['torch'] = None\nsys.modules['stable_baselines3'] = None\n"


def _run(code: str) -> dict:
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads(res.stdout)


@pytest.mark.slow
def test_every_shipped_model_acts_the_same_without_torch():
    free = _run(_BLOCK + _ACTIONS)
    assert not free["torch"] and not free["sb3"]
    full = _run(_ACTIONS)
    assert set(free["actions"]) == set(full["actions"]) and len(free["actions"]) >= 18
    assert free["actions"] == full["actions"]  # bit for bit: the same float64 arithmetic


def test_every_shipped_model_loads_and_a_table_acts_without_torch():
    code = _BLOCK + """
import gymnasium as gym, numpy as np, lce_jump_env
assert len([lce_jump_env.load_policy(n) for n in lce_jump_env.shipped_models()]) >= 18
pol = lce_jump_env.load_policy("table_period1_apex")
env = gym.make(pol.env_id, **pol.env_kwargs)
obs, info = env.reset(seed=0)
pol.reset(seed=0, env=env)
print(float(np.asarray(pol.act(obs, info)).ravel()[0]))
"""
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert -1.0 <= float(res.stdout.split()[-1]) <= 1.0


def test_a_missing_extra_is_named_with_the_install_command():
    code = ("import sys\nsys.modules['scipy'] = None\nsys.modules['scipy.spatial'] = None\n"
            "import lce_jump_env\n"
            "try:\n    lce_jump_env.load_policy('table_period1_apex')\n"
            "except ModuleNotFoundError as e:\n    print('ERR', e)\n")
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "ERR" in res.stdout and "scipy" in res.stdout
    assert 'pip install "lce_jump_env[control]"' in res.stdout


def _saved(obj) -> bytes:
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def test_the_reader_gives_what_torch_load_gives_for_every_shipped_weights_file():
    files = [(str(f), f.read_bytes()) for f in sorted(MODELS.glob("*/*.pt"))]
    files += [(f"{z}:policy.pth", zipfile.ZipFile(z).read("policy.pth"))
              for z in sorted(MODELS.glob("*/model.zip"))]
    assert len(files) >= 18
    for what, raw in files:
        mine = load_weights(raw, what)
        theirs = torch.load(io.BytesIO(raw), weights_only=True)
        assert list(mine) == list(theirs), what
        for k, v in theirs.items():
            assert mine[k].dtype == v.numpy().dtype and np.array_equal(mine[k], v.numpy()), k


def test_views_offsets_and_dtypes_are_read_as_torch_holds_them():
    big = torch.arange(24, dtype=torch.float64).reshape(4, 6)
    state = {"view": big[1:, ::2].t(), "half": torch.linspace(0, 1, 5, dtype=torch.float16),
             "empty": torch.zeros(0, 3), "scalar": torch.tensor(2.5)}
    got = load_weights(_saved(state), "x")
    for k, v in state.items():
        assert got[k].shape == tuple(v.shape) and got[k].dtype == v.numpy().dtype, k
        assert np.array_equal(got[k], v.numpy()), k


class _Payload:
    def __reduce__(self):
        return (print, ("ran",))


@pytest.mark.parametrize("state, named", [
    ({"w": _Payload()}, "print is not part"),
    ({"w": torch.zeros(3, dtype=torch.int64)}, "LongStorage"),
    ({"w": torch.nn.Parameter(torch.zeros(2))}, "_rebuild_parameter"),
])
def test_anything_but_float_tensors_is_refused_naming_the_global(state, named):
    with pytest.raises(ModelFolderError) as e:
        load_weights(_saved(state), "w.pt")
    msg = str(e.value)
    assert "not a file of plain tensor weights" in msg and named in msg and "\n" not in msg


def test_a_tensor_reaching_past_its_storage_is_refused():
    raw = _saved({"w": torch.zeros(4)})
    z = zipfile.ZipFile(io.BytesIO(raw))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as w:
        for n in z.namelist():
            data = z.read(n)
            if n.endswith("/data/0"):
                data = data[:8]  # two of its four floats
            w.writestr(n, data)
    with pytest.raises(ModelFolderError, match="holds 8 bytes, not 4 numbers"):
        load_weights(out.getvalue(), "w.pt")


def test_a_zip_without_a_pickle_is_refused():
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as w:
        w.writestr("a/b.txt", "hello")
    with pytest.raises(ModelFolderError, match="no single data.pkl"):
        load_weights(out.getvalue(), "w.pt")
