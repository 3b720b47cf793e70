# The shipped lce_jump_env/models/ppo_height_cycle: PPO on the height task with one decision per
# beating cycle, on the mean-apex objective of configs/ppo_height_offset.yaml (each jump pays
# what it exceeds the offset 5 by, no light cost), with a longer horizon (gamma 0.995) and
# twice the steps (5 M). 48 min on the 2-core machine at a load of 5-13; the exported model is
# the run's best by its training evaluation (32 episodes, seeds 10000..).
#   python -m agents.train --algo ppo --env LCEBalloonJumpCycle-v0 --config configs/ppo_height_g995.yaml \
#       --seed 2 --eval-episodes 32 --export lce_jump_env/models/ppo_height_cycle
# It was chosen among five height policies by their mean apex on 200 selection seeds
# (50000..50199, apart from the benchmark's 20000..): this one 4.98, the earlier
# configs/ppo_height_offset.yaml model 4.95, its seed-1 5 M run 4.95, this run's last model
# 4.93, configs/ppo_height_discrete.yaml 4.91 (the constant a = +1: 4.39).
#   python -m agents.evaluate DIR --seed 50000 --episodes 200

LCEBalloonJumpCycle-v0:
  n_envs: 16
  n_timesteps: 5000000
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
  env_kwargs: {task: height, task_kwargs: {w_light: 0.0, offset: 5.0}}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
