algo: sac
env_id: LCEBalloonJumpCycle-v0
task: periodic
seed: 0
config_file: configs/sac.yaml
LCEBalloonJumpCycle-v0:
  n_envs: 4
  n_timesteps: 150000
  policy: MlpPolicy
  policy_kwargs:
    net_arch:
    - 128
    - 128
  env_kwargs:
    task_kwargs:
      period: 2
  normalize:
    norm_obs: true
    norm_reward: false
  learning_rate: 0.001
  buffer_size: 100000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.95
  tau: 0.02
  train_freq: 4
  gradient_steps: 2
  ent_coef: auto
