# PPO (a Gaussian policy on the continuous action) on "hold": starts within
# 1e-3 of the h = 2.505 period-1 orbit, one decision per apex of a jump. The env shows the orbit's own
# coordinates (obs_mode: orbit, the sensed section state's deviation from the orbit and the
# section LQR's action) and pays the dense reward exp(-q / 1) of the section LQR's cost-to-go
# (task_kwargs dense; the benchmark judges the registered task's is_success). Env options only:
#   python -m agents.train --algo ppo --env LCEBalloonJumpApexHold-v0 --config configs/ppo_hold_apex_orbit.yaml --run-dir runs/ppo_orbit_hold_apex
#   python -m rl_zoo3.train --algo ppo --env LCEBalloonJumpApexHold-v0 --gym-packages lce_jump_env --conf-file configs/ppo_hold_apex_orbit.yaml
LCEBalloonJumpApexHold-v0:
  n_envs: 16
  n_timesteps: 300000
  policy: MlpPolicy
  normalize: false
  policy_kwargs: {net_arch: [64, 64], log_std_init: -2.0}
  env_kwargs: {obs_mode: orbit, task_kwargs: {dense: 1.0}}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
