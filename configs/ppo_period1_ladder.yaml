# PPO on the period-1 task (cycle decisions) with a shaping term toward the h = 11.5 orbit of one
# jump every 3 beats (stable at I <= 0.49, weakly unstable at 0.51: multiplier 1.22), which the
# chaos at a = +1 approaches by climbing a ladder of growing jumps (9.7, 10.9, 11.9, 14.5).
#   python -m agents.train --algo ppo --env LCEBalloonJumpCycle-v0 --config configs/ppo_period1_ladder.yaml --run-dir runs/ppo_ladder
LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 2000000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [128, 128], log_std_init: 0.0}
  env_kwargs: {task_kwargs: {target: 11.5, w_target: 1.0, sigma_target: 1.0}}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.002
  clip_range: 0.2
