# PPO on period 2 with one decision per beating cycle, small exploration noise: with the
# default std (0.6 of the band) the training noise kicks the balloon off any period-2 orbit every
# cycle, so settling is never rewarded during training. log_std_init -2 (std 0.14) lets it settle.
#   python -m agents.train --algo ppo --env LCEBalloonJumpCycle-v0 --config configs/ppo_period2_cycle.yaml

LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 1.5e6
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -2.0}
  env_kwargs: {task_kwargs: {period: 2}}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
