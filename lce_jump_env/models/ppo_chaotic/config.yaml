algo: ppo
env_id: LCEBalloonJumpChaotic-v0
task: chaotic
seed: 0
config_file: configs/ppo_chaotic.yaml
LCEBalloonJumpChaotic-v0:
  n_envs: 16
  n_timesteps: 2000000
  policy: MlpPolicy
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: 0.0
  env_kwargs: {}
  normalize:
    norm_obs: true
    norm_reward: true
  n_steps: 512
  batch_size: 2048
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.005
  clip_range: 0.2
