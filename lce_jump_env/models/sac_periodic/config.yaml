algo: sac
env_id: LCEBalloonJump-v0
task: periodic
seed: 0
config_file: configs/sac.yaml
LCEBalloonJump-v0:
  n_envs: 4
  n_timesteps: 20000
  policy: MlpPolicy
  policy_kwargs:
    net_arch:
    - 128
    - 128
  env_kwargs: {}
  normalize:
    norm_obs: true
    norm_reward: false
  learning_rate: 0.001
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.98
  tau: 0.02
  train_freq: 4
  gradient_steps: 2
  ent_coef: auto
