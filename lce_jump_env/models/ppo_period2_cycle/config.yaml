algo: ppo
env_id: LCEBalloonJumpCycle-v0
task: periodic
seed: 0
config_file: configs/ppo.yaml
LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 2000000
  policy: MlpPolicy
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -0.5
  env_kwargs:
    task_kwargs:
      period: 2
  normalize:
    norm_obs: true
    norm_reward: true
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
