algo: ppo
env_id: LCEBalloonJumpApexHold-v0
task: periodic
seed: 0
config_file: configs/ppo_hold_apex_orbit.yaml
LCEBalloonJumpApexHold-v0:
  n_envs: 16
  n_timesteps: 300000
  policy: MlpPolicy
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -2.0
  env_kwargs:
    obs_mode: orbit
    task_kwargs:
      dense: 1.0
  normalize: false
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
