# The shipped lce_jump_env/models/fqi_height_cycle: fitted Q iteration (agents.fqi) on the height task
# with one decision per beating cycle. The simulator is the training's generative model only:
# each sampled section state's beat is simulated under both bang-bang levels, and the policy is
# the greedy action of the fitted Q of the observation's section state (no simulator at run
# time). Each apex pays what it exceeds the offset 5 by (the mean-apex objective of
# configs/ppo_height_g995.yaml), no light cost. Retrain and export:
#   python -m agents.fqi --config configs/fqi_height_cycle.yaml --out runs/fqi_height_cycle
#   python -m agents.fqi --export runs/fqi_height_cycle lce_jump_env/models/fqi_height_cycle
# Rounds are chosen by the mean apex on the selection seeds 50000.. (never the benchmark's).

LCEBalloonJumpCycle-v0:
  env_kwargs: {task: height, task_kwargs: {w_light: 0.0, offset: 5.0}}
  levels: [-1.0, 1.0]
  gamma: 0.95
  rounds: 6
  iters_first: 40
  iters: 20
  epochs: 2
  batch_size: 2048
  lr: 1.0e-3
  hidden: 256
  n_random_envs: 2048
  n_policy_envs: 1024
  explore_eps: 0.2
  eval_episodes: 64
  eval_seed: 50000
  seed: 0
