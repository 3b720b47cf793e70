# PPO on the periodic task (k = 1, I = 0.51 +- 0.05), one decision per beating cycle, with
# - the reverse start-state curriculum of agents/curriculum.py (episodes start on states of
#   model-predictive episodes, ever more beats before they captured the orbit),
# - the deviation from the h = 2.505 period-1 orbit's section state as extra observations
#   (y, ydot, r, phi at the maximum of r; lce_jump_env/control/features.py), so the feedback needs weights of order one,
# - a training-time shaping term toward that orbit.
# is_success, evaluation and the benchmark use the registered task and its own (chaotic) start.
#   python -m agents.curriculum --env LCEBalloonJumpCycle-v0 --episodes 32 --out runs/pool_period1_cycle.npz
#   python -m agents.train --algo ppo --env LCEBalloonJumpCycle-v0 \
#       --config configs/ppo_period1_curriculum.yaml --curriculum runs/pool_period1_cycle.npz

LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 2000000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [128, 128], log_std_init: -1.5}
  env_kwargs: {task_kwargs: {sigma: 0.1, target: 2.505, w_target: 1.0, sigma_target: 0.25}}
  vec_env_wrapper:
    - agents.features.OrbitFeaturesVecEnv: {scale: 0.005}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
