# PPO on the height task with one decision per beating cycle (LCEBalloonJumpCycle-v0 with the
# height task; 120 decisions, about 406 time units per episode).
#   python -m agents.train --algo ppo --env LCEBalloonJumpCycle-v0 --config configs/ppo_height_cycle.yaml

LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 1000000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
  env_kwargs: {task: height}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
