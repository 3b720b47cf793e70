# PPO (a Gaussian policy on the continuous action) on capture at the apex (starts within 1e-2 of
# the h = 2.505 period-1 orbit, one decision per apex of a jump), started from a policy
# distilled from the model-based table_period1_apex by guided DAgger (agents.imitate --expert
# table --table-margin: the table labels every state the policy visits with the candidate
# nearest the policy's action among those whose lookahead value is within the margin of the
# best; the network's mean is fitted to the labels). The env shows the orbit's coordinates and
# the state (obs_mode: orbit_state) and pays the dense reward exp(-q / 10) of the section LQR's
# cost-to-go in PPO's fine-tuning (the benchmark judges the registered task's is_success). Env
# options only. An experiment (docs/training.md: it did not reach the
# issue's goal: 27 % capture, and PPO from it stayed there; stopped at 75 k steps), so no
# model is shipped:
#   python -m agents.imitate --env LCEBalloonJumpApexCapture-v0 --config configs/ppo_dagger_capture_apex.yaml --expert table --table-model table_period1_apex --table-margin 0.1 --fit-near 10 --rounds 6 --n-envs 64 --epochs 40 --run-dir runs/dagger_capture_apex
#   python -m agents.train --algo ppo --env LCEBalloonJumpApexCapture-v0 --config configs/ppo_dagger_capture_apex.yaml --init-from runs/dagger_capture_apex --run-dir runs/ppo_dagger_capture_apex --total-timesteps 150000 --eval-freq 25000 --eval-episodes 64
#   python -m rl_zoo3.train --algo ppo --env LCEBalloonJumpApexCapture-v0 --gym-packages lce_jump_env --conf-file configs/ppo_dagger_capture_apex.yaml -i runs/dagger_capture_apex/model.zip
LCEBalloonJumpApexCapture-v0:
  n_envs: 16
  n_timesteps: 150000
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
