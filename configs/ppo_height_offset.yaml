# PPO on the height task with one decision per beating cycle, trained on a mean-apex objective:
# each jump pays what it exceeds the offset by (HeightTask offset), no light cost. With the
# registered reward (the sum of the heights, minus the light) PPO learns almost nothing: a
# constant a = +1 raises that sum by only 6 % over a = 0 (335 vs 316 on seeds 900..915,
# fewer but higher jumps), less than the chaos' scatter between episodes.
#   python -m agents.train --algo ppo --env LCEBalloonJumpCycle-v0 --config configs/ppo_height_offset.yaml

LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 2500000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
  env_kwargs: {task: height, task_kwargs: {w_light: 0.0, offset: 5.0}}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2

# the same objective at 800 decisions of 0.5 time units
#   python -m agents.train --algo ppo --env LCEBalloonJumpHeight-v0 --config configs/ppo_height_offset.yaml
LCEBalloonJumpHeight-v0:
  n_envs: 16
  n_timesteps: 1500000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
  env_kwargs: {task_kwargs: {w_light: 0.0, offset: 5.0}}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
