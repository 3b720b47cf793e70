algo: ppo
env_id: LCEBalloonJumpCycle-v0
task: height
seed: 0
config_file: configs/ppo_height_discrete.yaml
LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 3000000
  policy: MlpPolicy
  policy_kwargs:
    net_arch:
    - 64
    - 64
  env_kwargs:
    task: height
    task_kwargs:
      w_light: 0.0
      offset: 5.0
    action_levels: 21
  normalize:
    norm_obs: true
    norm_reward: true
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.002
  clip_range: 0.2
