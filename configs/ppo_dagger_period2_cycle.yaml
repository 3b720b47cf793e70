# PPO (a Gaussian policy on the continuous action) on period 2 from the chaos, one decision per
# beat, started from a policy distilled from the model-based table_period2_cycle by DAgger
# (agents.imitate --expert table: the table labels every state the policy visits; the network's
# mean is fitted to the labels). The env's state observation and the task's own reward; env
# options only. An experiment (docs/training.md: it did not reach the
# issue's goal), so no model is shipped:
#   python -m agents.imitate --env LCEBalloonJumpPeriod2Cycle-v0 --config configs/ppo_dagger_period2_cycle.yaml --expert table --table-model table_period2_cycle --table-margin 0.1 --rounds 4 --n-envs 64 --epochs 30 --run-dir runs/dagger_period2_cycle
#   python -m agents.train --algo ppo --env LCEBalloonJumpPeriod2Cycle-v0 --config configs/ppo_dagger_period2_cycle.yaml --init-from runs/dagger_period2_cycle --run-dir runs/ppo_dagger_period2_cycle --total-timesteps 200000 --eval-freq 25000 --eval-episodes 64
#   python -m rl_zoo3.train --algo ppo --env LCEBalloonJumpPeriod2Cycle-v0 --gym-packages lce_jump_env --conf-file configs/ppo_dagger_period2_cycle.yaml -i runs/dagger_period2_cycle/model.zip
LCEBalloonJumpPeriod2Cycle-v0:
  n_envs: 16
  n_timesteps: 200000
  policy: MlpPolicy
  normalize: false
  policy_kwargs: {net_arch: [256, 256], log_std_init: -2.0}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 1.0e-4
  ent_coef: 0.0
  clip_range: 0.1
