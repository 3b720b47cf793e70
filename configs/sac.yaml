# SAC hyperparameters, RL Zoo layout: one block per env id (see configs/ppo.yaml).
# SAC updates once per env step, so it learns at ~100 steps/s on 2 cores: budgets are small.

LCEBalloonJump-v0:
  n_envs: 4
  n_timesteps: 20000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: false}
  policy_kwargs: {net_arch: [128, 128]}
  env_kwargs: {}
  learning_rate: 1.0e-3
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.98
  tau: 0.02
  train_freq: 4
  gradient_steps: 2
  ent_coef: auto

LCEBalloonJumpHeight-v0:
  n_envs: 4
  n_timesteps: 80000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: false}
  policy_kwargs: {net_arch: [128, 128]}
  env_kwargs: {}
  learning_rate: 1.0e-3
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.98
  tau: 0.02
  train_freq: 4
  gradient_steps: 2
  ent_coef: auto

LCEBalloonJumpChaotic-v0:
  n_envs: 4
  n_timesteps: 20000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: false}
  policy_kwargs: {net_arch: [128, 128]}
  env_kwargs: {}
  learning_rate: 1.0e-3
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.98
  tau: 0.02
  train_freq: 4
  gradient_steps: 2
  ent_coef: auto

LCEBalloonJumpTargetHeight-v0:
  n_envs: 4
  n_timesteps: 20000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: false}
  policy_kwargs: {net_arch: [128, 128]}
  env_kwargs: {}
  learning_rate: 1.0e-3
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.98
  tau: 0.02
  train_freq: 4
  gradient_steps: 2
  ent_coef: auto

# period2_cycle: period 2 with one decision per beating cycle (see configs/ppo.yaml)
LCEBalloonJumpCycle-v0:
  n_envs: 4
  n_timesteps: 150000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: false}
  policy_kwargs: {net_arch: [128, 128]}
  env_kwargs: {task_kwargs: {period: 2}}
  learning_rate: 1.0e-3
  buffer_size: 100000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.95
  tau: 0.02
  train_freq: 4
  gradient_steps: 2
  ent_coef: auto
