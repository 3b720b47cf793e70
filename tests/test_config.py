"""Typed training configs: the shipped YAML files load; malformed blocks give clear errors."""

from __future__ import annotations

import pytest

pytest.importorskip("stable_baselines3")
yaml = pytest.importorskip("yaml")

from agents.lib.config import ConfigError, TrainConfig, load_config  # noqa: E402


@pytest.mark.parametrize("algo", ["ppo", "sac"])
@pytest.mark.parametrize("env_id", ["LCEBalloonJump-v0", "LCEBalloonJumpHeight-v0",
                                    "LCEBalloonJumpChaotic-v0", "LCEBalloonJumpTargetHeight-v0"])
def test_shipped_configs_load_and_round_trip(algo, env_id, tmp_path):
    cfg = load_config(f"configs/{algo}.yaml", algo, env_id)
    assert cfg.n_envs >= 1 and cfg.n_timesteps >= 1
    assert isinstance(cfg.policy_kwargs, dict)
    assert isinstance(cfg.algo_kwargs["learning_rate"], float)  # "1.0e-3" strings coerced
    path = tmp_path / "round.yaml"
    path.write_text(yaml.safe_dump(cfg.to_block()))
    assert load_config(path, algo, env_id) == cfg


def _write(tmp_path, block, env_id="LCEBalloonJump-v0"):
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump({env_id: block}))
    return p


def test_unknown_key_is_named(tmp_path):
    p = _write(tmp_path, {"n_envs": 2, "n_timesteps": 100, "policy": "MlpPolicy", "lerning_rate": 1e-3})
    with pytest.raises(ConfigError, match="lerning_rate"):
        load_config(p, "ppo", "LCEBalloonJump-v0")


def test_sac_key_rejected_for_ppo(tmp_path):
    p = _write(tmp_path, {"n_timesteps": 100, "buffer_size": 1000})
    with pytest.raises(ConfigError, match="buffer_size"):
        load_config(p, "ppo", "LCEBalloonJump-v0")


def test_non_number_and_bad_types(tmp_path):
    with pytest.raises(ConfigError, match="learning_rate"):
        load_config(_write(tmp_path, {"learning_rate": "fast"}), "ppo", "LCEBalloonJump-v0")
    with pytest.raises(ConfigError, match="n_envs"):
        load_config(_write(tmp_path, {"n_envs": 2.5}), "ppo", "LCEBalloonJump-v0")
    with pytest.raises(ConfigError, match="policy_kwargs"):
        load_config(_write(tmp_path, {"policy_kwargs": "dict(net_arch=[8])"}), "ppo",
                    "LCEBalloonJump-v0")
    with pytest.raises(ConfigError, match="net_arhc"):
        load_config(_write(tmp_path, {"policy_kwargs": {"net_arhc": [8]}}), "ppo", "LCEBalloonJump-v0")
    with pytest.raises(ConfigError, match="norm_obz"):
        load_config(_write(tmp_path, {"normalize": {"norm_obz": True}}), "ppo", "LCEBalloonJump-v0")


def test_missing_block_file_and_algo(tmp_path):
    p = _write(tmp_path, {"n_timesteps": 100})
    with pytest.raises(ConfigError, match="no block for env id 'Other-v0'"):
        load_config(p, "ppo", "Other-v0")
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "missing.yaml", "ppo", "LCEBalloonJump-v0")
    with pytest.raises(ConfigError, match="unknown algo 'dqn'"):
        load_config(p, "dqn", "LCEBalloonJump-v0")
    bad = tmp_path / "bad.yaml"
    bad.write_text("LCEBalloonJump-v0: [unclosed")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad, "ppo", "LCEBalloonJump-v0")


def test_schedules_and_normalize_forms(tmp_path):
    cfg = load_config(_write(tmp_path, {"learning_rate": "lin_1e-3", "normalize": True,
                                        "policy_kwargs": {"activation_fn": "Tanh"}}),
                      "ppo", "LCEBalloonJump-v0")
    kw = cfg.model_kwargs()
    assert kw["learning_rate"](1.0) == pytest.approx(1e-3)
    assert kw["learning_rate"](0.5) == pytest.approx(5e-4)
    assert cfg.normalize == {}
    import torch.nn as nn

    assert kw["policy_kwargs"]["activation_fn"] is nn.Tanh
    assert TrainConfig("sac", "X-v0", normalize=False).normalize is None


def test_every_block_of_every_shipped_config_loads():
    from pathlib import Path

    files = sorted(Path("configs").glob("*.yaml"))
    assert {"ppo.yaml", "sac.yaml", "ppo_period1.yaml"} <= {f.name for f in files}
    for f in files:
        if f.name.startswith("fqi"):  # agents.fqi's settings, not an SB3 block
            from agents.fqi import FQIConfig, load_config as load_fqi

            assert FQIConfig.from_dict(load_fqi(str(f))).env_id in yaml.safe_load(f.read_text())
            continue
        if f.name.startswith("fvi"):  # agents.fvi's settings
            from agents.fvi import FVIConfig
            from agents.lib.settings import load_settings_file

            cfg = FVIConfig.from_dict(load_settings_file(str(f), "FVIConfig"))
            assert cfg.env_id in yaml.safe_load(f.read_text())
            continue
        if f.name.startswith("table_adaptive"):  # agents.adapt_table's settings
            from agents.adapt_table import AdaptConfig
            from agents.lib.settings import load_settings_file

            cfg = AdaptConfig.from_dict(load_settings_file(str(f), "AdaptConfig"))
            assert Path(cfg.base).is_dir(), (f, cfg.base)
            continue
        if f.name.startswith("table_scan"):  # agents.scan_table's settings
            from agents.lib.settings import load_settings_file
            from lce_jump_env.control.holdscan import check_settings

            cfg = load_settings_file(str(f), "scan_table")
            assert Path(cfg.pop("base")).is_dir(), f
            check_settings(cfg, str(f))
            continue
        algo = "sac" if f.name.startswith("sac") else "ppo"
        for env_id in yaml.safe_load(f.read_text()):
            cfg = load_config(f, algo, env_id)
            assert cfg.n_timesteps >= 1, (f, env_id)
