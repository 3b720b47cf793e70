# A categorical policy over 21 levels of the band, distilled from the planner fvi by
# agents.distill (the policy net and action head below are the student's), with the orbit's
# deviation features at two scales. The PPO keys serve the fine-tuning of the distilled policy:
#   python -m agents.distill --config configs/distill_period1_cycle.yaml --out runs/distill_period1
#   python -m agents.train --resume runs/distill_period1 --total-timesteps 300000   # optional PPO

LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 300000
  policy: MlpPolicy
  normalize: false
  policy_kwargs: {net_arch: {pi: [256, 256], vf: [64, 64]}, ortho_init: false}
  env_kwargs: {action_levels: 21}
  vec_env_wrapper:
    - agents.features.OrbitFeaturesVecEnv: {scale: 0.005, lqr_feature: true}
    - agents.features.OrbitFeaturesVecEnv: {scale: 0.05}
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: 1.0e-5
  ent_coef: 0.0
  clip_range: 0.1

# the same student on the capture step (starts within 1e-2 of the orbit's section state)
#   python -m agents.distill --env LCEBalloonJumpCapture-v0 --config configs/distill_period1_cycle.yaml --out runs/distill_capture
LCEBalloonJumpCapture-v0:
  n_envs: 16
  n_timesteps: 300000
  policy: MlpPolicy
  normalize: false
  policy_kwargs: {net_arch: {pi: [256, 256], vf: [64, 64]}, ortho_init: false}
  env_kwargs: {action_levels: 21}
  vec_env_wrapper:
    - agents.features.OrbitFeaturesVecEnv: {scale: 0.005, lqr_feature: true}
    - agents.features.OrbitFeaturesVecEnv: {scale: 0.05}
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: 1.0e-5
  ent_coef: 0.0
  clip_range: 0.1
