algo: ppo
env_id: LCEBalloonJumpCycle-v0
task: periodic
seed: 0
config_file: configs/ppo_period1.yaml
LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 600000
  policy: MlpPolicy
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -0.5
  env_kwargs: {}
  normalize:
    norm_obs: true
    norm_reward: true
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
