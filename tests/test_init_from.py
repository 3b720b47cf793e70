"""``agents.train --init-from``: a new run that starts from a trained model's policy weights (a
curriculum over env options: hold -> capture), read without unpickling; mismatches and
normalised configs are clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parent.parent
TINY = ["--n-envs", "2", "--no-progress-bar", "--eval-episodes", "1", "--n-eval-envs", "1",
        "--total-timesteps", "64", "--eval-freq", "100000"]
HOLD = ["--algo", "ppo", "--env", "LCEBalloonJumpHold-v0", "--config",
        str(ROOT / "configs" / "ppo_hold_orbit.yaml")]
CAPTURE = ["--algo", "ppo", "--env", "LCEBalloonJumpCapture-v0", "--config",
           str(ROOT / "configs" / "ppo_hold_capture_orbit.yaml")]


@pytest.fixture(scope="module")
def hold_run(tmp_path_factory):
    from agents.train import main

    d = tmp_path_factory.mktemp("runs") / "hold"
    assert main([*HOLD, "--run-dir", str(d), *TINY]) == 0
    return d


def test_a_run_starts_from_the_weights_of_another(hold_run, tmp_path):
    import torch
    from stable_baselines3 import PPO

    from agents.lib.config import read_yaml
    from agents.lib.training import init_weights
    from agents.train import main
    from lce_jump_env.envs.vector import make_sb3_vec_env

    d = tmp_path / "capture"
    assert main([*CAPTURE, "--init-from", str(hold_run), "--run-dir", str(d), *TINY]) == 0
    assert read_yaml(d / "config.yaml")["init_from"] == str(hold_run)
    # the weights loaded are the source's, every tensor (a fresh model's differ)
    env = make_sb3_vec_env("LCEBalloonJumpCapture-v0", 2, obs_mode="orbit",
                           task_kwargs={"dense": 10.0})
    kw = dict(policy_kwargs={"net_arch": [64, 64], "log_std_init": -2.0}, n_steps=128,
              batch_size=128, seed=5, device="cpu")
    model = PPO("MlpPolicy", env, **kw)
    src = PPO.load(hold_run / "model.zip", device="cpu").policy.state_dict()
    assert not all(torch.equal(v, src[k]) for k, v in model.policy.state_dict().items())
    init_weights(model, hold_run)
    assert all(torch.equal(v, src[k]) for k, v in model.policy.state_dict().items())


def test_a_source_that_does_not_fit_is_a_clear_error(hold_run, tmp_path, capsys):
    from stable_baselines3 import PPO

    from agents.lib.config import ConfigError
    from agents.lib.training import init_weights
    from agents.train import main
    from lce_jump_env.envs.vector import make_sb3_vec_env

    other = PPO("MlpPolicy", make_sb3_vec_env("LCEBalloonJumpHold-v0", 2), n_steps=64,
                batch_size=64, device="cpu")  # the state observation: 10 inputs, not 5
    with pytest.raises(ConfigError, match="does not fit"):
        init_weights(other, hold_run)
    assert main([*CAPTURE, "--init-from", str(tmp_path / "nothing"), "--run-dir",
                 str(tmp_path / "a"), *TINY]) == 2
    assert "has no model.zip" in capsys.readouterr().err
    assert main(["--algo", "ppo", "--config", str(ROOT / "configs" / "ppo.yaml"), "--init-from",
                 str(hold_run), "--run-dir", str(tmp_path / "b"), *TINY]) == 2
    assert "normalize: false" in capsys.readouterr().err
