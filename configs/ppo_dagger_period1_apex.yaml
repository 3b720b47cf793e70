# PPO (a Gaussian policy on the continuous action) on period 1 from the chaos, one decision per
# apex of a jump, started from a policy distilled from the model-based table_period1_apex by
# DAgger (agents.imitate --expert table: the table labels every state the policy visits; the
# network's mean is fitted to the labels, no simulator in the loop at run time). The env shows
# the orbit's coordinates and the state (obs_mode: orbit_state) and pays the dense reward
# exp(-q / 10) of the section LQR's cost-to-go in PPO's fine-tuning (task_kwargs dense; the
# benchmark judges the registered task's is_success). Env options only. An experiment (docs/training.md: it did not reach the
# issue's goal; the DAgger run was stopped after 4 fits, its policy 0 of 200 from the chaos, and
# the PPO step not run), so no model is shipped:
#   python -m agents.imitate --env LCEBalloonJumpApex-v0 --config configs/ppo_dagger_period1_apex.yaml --expert table --table-model table_period1_apex --rounds 10 --n-envs 64 --epochs 30 --run-dir runs/dagger_period1_apex
#   python -m agents.train --algo ppo --env LCEBalloonJumpApex-v0 --config configs/ppo_dagger_period1_apex.yaml --init-from runs/dagger_period1_apex --run-dir runs/ppo_dagger_period1_apex
#   python -m rl_zoo3.train --algo ppo --env LCEBalloonJumpApex-v0 --gym-packages lce_jump_env --conf-file configs/ppo_dagger_period1_apex.yaml -i runs/dagger_period1_apex/model.zip
LCEBalloonJumpApex-v0:
  n_envs: 16
  n_timesteps: 300000
  policy: MlpPolicy
  normalize: false
  policy_kwargs: {net_arch: [256, 256], log_std_init: -2.0}
  env_kwargs: {obs_mode: orbit_state, task_kwargs: {dense: 10.0}}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 1.0e-4
  ent_coef: 0.0
  clip_range: 0.1
