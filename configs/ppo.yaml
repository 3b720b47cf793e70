# PPO hyperparameters, RL Zoo layout: one block per env id.
# Used by `python -m agents.train --algo ppo` and by
# `python -m rl_zoo3.train --algo ppo --gym-packages lce_jump_env --conf-file configs/ppo.yaml`.
# policy_kwargs is a mapping; every key not in (n_envs, n_timesteps, policy, normalize,
# policy_kwargs, env_kwargs) is a keyword of stable_baselines3.PPO.

# periodic: stabilise period-1 jumping out of chaos (I = 0.51 +- 0.05), a decision every 0.5
LCEBalloonJump-v0:
  n_envs: 16
  n_timesteps: 300000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
  env_kwargs: {}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2

# height: jump high, paying for the light
LCEBalloonJumpHeight-v0:
  n_envs: 16
  n_timesteps: 300000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
  env_kwargs: {}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2

# chaotic: sustain chaos starting from period-2 jumping (I = 0.44 +- 0.04)
LCEBalloonJumpChaotic-v0:
  n_envs: 16
  n_timesteps: 300000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
  env_kwargs: {}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2

# target_height: every apex at height 3
LCEBalloonJumpTargetHeight-v0:
  n_envs: 16
  n_timesteps: 300000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
  env_kwargs: {}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2

# period2: stabilise period-2 jumping out of chaos (I = 0.51 +- 0.05; period-2 orbits exist in
# the band, e.g. at I = 0.47). A return comes every ~7 decisions, so a longer horizon (gamma).
# A run of this block was stopped at 0.5M steps without progress: no model is shipped; the
# cycle variant below is the one that learns.
LCEBalloonJumpPeriod2-v0:
  n_envs: 16
  n_timesteps: 2000000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
  env_kwargs: {}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2

# period2_cycle: the same task (period 2) with one decision per beating cycle (a Poincare return
# of r), 120 decisions per episode. The registered Cycle variant is k = 1; env_kwargs set k = 2.
# (configs/ppo_period1.yaml holds the k = 1 block of this env id.)
LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 2000000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
  env_kwargs: {task_kwargs: {period: 2}}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
