# PPO on period 2 with one decision per beating cycle, a decaying learning rate and half the
# initial exploration noise of the configs/ppo.yaml block. An experiment: it did no better on
# its own evaluation seeds than the shipped policy (configs/ppo.yaml), so no model is shipped.
#   python -m agents.train --algo ppo --env LCEBalloonJumpCycle-v0 --config configs/ppo_period2_cycle.yaml

LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 1200000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.0}
  env_kwargs: {task_kwargs: {period: 2}}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: lin_3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
