# PPO with a categorical policy over 21 levels of the band (env option action_levels) on the
# height task with one decision per beating cycle, on the mean-apex objective of
# configs/ppo_height_offset.yaml (each jump pays what it exceeds the offset by, no light cost).
#   python -m agents.train --algo ppo --env LCEBalloonJumpCycle-v0 --config configs/ppo_height_discrete.yaml

LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 3000000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64]}
  env_kwargs: {task: height, task_kwargs: {w_light: 0.0, offset: 5.0}, action_levels: 21}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.002
  clip_range: 0.2
