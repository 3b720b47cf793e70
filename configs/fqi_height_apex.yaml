# The shipped lce_jump_env/models/fqi_height_apex: fitted Q iteration (agents.fqi) on the height task
# with one decision per apex of a jump (decision: apex), the hopping robot's decision point.
# As configs/fqi_height_cycle.yaml otherwise: each sampled section state (y, r, rdot, phi) at an
# apex is simulated to the next apex under both bang-bang levels; the policy is the greedy action
# of the fitted Q of the observation's section state (no simulator at run time). Each apex pays
# what it exceeds the offset 5 by, no light cost. Retrain and export:
#   python -m agents.fqi --config configs/fqi_height_apex.yaml --out runs/fqi_height_apex
#   python -m agents.fqi --export runs/fqi_height_apex lce_jump_env/models/fqi_height_apex
# Rounds are chosen by the mean apex on the selection seeds 50000.. (never the benchmark's):
# round 4 of 5 (28.4 min on the 2-core machine).

LCEBalloonJumpCycle-v0:
  env_kwargs: {task: height, decision: apex, task_kwargs: {w_light: 0.0, offset: 5.0}}
  levels: [-1.0, 1.0]
  gamma: 0.95
  rounds: 5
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
