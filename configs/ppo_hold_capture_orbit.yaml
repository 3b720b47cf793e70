# PPO (a Gaussian policy on the continuous action) on "capture": starts within 1e-2 of the
# h = 2.505 period-1 orbit, one decision per beat, in the orbit's own coordinates (obs_mode:
# orbit) with the dense reward exp(-q / 10) of the section LQR's cost-to-go (task_kwargs
# dense: ten times wider than on hold, so that a start 1e-2 off still sees a gradient); the
# benchmark judges the registered task's is_success. Env options only. A curriculum: the run
# starts from the weights of the hold policy (configs/ppo_hold_orbit.yaml, shipped as
# ppo_orbit_hold); from scratch PPO learned nothing here in 600 k steps.
#   python -m agents.train --algo ppo --env LCEBalloonJumpCapture-v0 --config configs/ppo_hold_capture_orbit.yaml --init-from lce_jump_env/models/ppo_orbit_hold --run-dir runs/ppo_orbit_capture
#   python -m rl_zoo3.train --algo ppo --env LCEBalloonJumpCapture-v0 --gym-packages lce_jump_env --conf-file configs/ppo_hold_capture_orbit.yaml -i lce_jump_env/models/ppo_orbit_hold/model.zip
LCEBalloonJumpCapture-v0:
  n_envs: 16
  n_timesteps: 600000
  policy: MlpPolicy
  normalize: false
  policy_kwargs: {net_arch: [64, 64], log_std_init: -2.0}
  env_kwargs: {obs_mode: orbit, task_kwargs: {dense: 10.0}}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
# the same at the apex, from ppo_orbit_hold_apex:
#   python -m agents.train --algo ppo --env LCEBalloonJumpApexCapture-v0 --config configs/ppo_hold_capture_orbit.yaml --init-from lce_jump_env/models/ppo_orbit_hold_apex --run-dir runs/ppo_orbit_capture_apex
LCEBalloonJumpApexCapture-v0:
  n_envs: 16
  n_timesteps: 600000
  policy: MlpPolicy
  normalize: false
  policy_kwargs: {net_arch: [64, 64], log_std_init: -2.0}
  env_kwargs: {obs_mode: orbit, task_kwargs: {dense: 10.0}}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
