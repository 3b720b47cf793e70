# PPO on the chaotic task: restore chaotic jumping at I = 0.44 (+- 0.04), where the balloon
# settles on period-2 jumping; a decision every 0.5 time units.
#   python -m agents.train --algo ppo --env LCEBalloonJumpChaotic-v0 --config configs/ppo_chaotic.yaml --run-dir runs/ppo_chaotic
LCEBalloonJumpChaotic-v0:
  n_envs: 16
  n_timesteps: 2000000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: 0.0}
  env_kwargs: {}
  n_steps: 512
  batch_size: 2048
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.005
  clip_range: 0.2
