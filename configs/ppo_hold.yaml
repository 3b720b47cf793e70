# PPO on the graded step "hold": starts within 1e-3 of the h = 2.505 period-1 orbit (cycle
# decisions), observations with the orbit deviation magnified and the section LQR's action as a
# feature (lce_jump_env.control.features), and the dense
# training-time reward exp(-q/rho) of the section LQR's cost-to-go (w_lqr; the benchmark judges
# the registered task's is_success).
#   python -m agents.train --algo ppo --env LCEBalloonJumpHold-v0 --config configs/ppo_hold.yaml --run-dir runs/ppo_hold
LCEBalloonJumpHold-v0:
  n_envs: 16
  n_timesteps: 300000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -2.0}
  env_kwargs: {}
  vec_env_wrapper:
    - agents.features.OrbitFeaturesVecEnv: {scale: 0.005, w_lqr: 1.0, lqr_feature: true}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
