# PPO on the registered periodic task (k = 1) with one decision per beating cycle.
# configs/ppo.yaml's LCEBalloonJumpCycle-v0 block is the period-2 experiment; this file holds
# the k = 1 one (same hyperparameters, the registered task kwargs).
#   python -m agents.train --algo ppo --env LCEBalloonJumpCycle-v0 --config configs/ppo_period1.yaml

LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 600000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
  env_kwargs: {}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
