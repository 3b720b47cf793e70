# PPO on the periodic task (k = 1, I = 0.51 +- 0.05) with one decision per beating cycle,
# trained with a shaping term toward the least unstable period-1 orbit (h = 5.89, one jump per
# two beats; found by python -m agents.orbit_search, targeted by lce_jump_env/control/mpc.py). The shaping
# changes the training reward only: is_success, the evaluation and the benchmark use the
# registered task.
#   python -m agents.train --algo ppo --env LCEBalloonJumpCycle-v0 --config configs/ppo_period1_shaped.yaml

LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 2500000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [128, 128], log_std_init: -1.0}
  env_kwargs: {task_kwargs: {sigma: 0.1, target: 5.89, w_target: 1.0, sigma_target: 0.5}}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
