# The shipped lce_jump_env/models/fqi_height_apex_family: fitted Q iteration (agents.fqi) on the
# height task with one decision per apex, trained over the family of plants (domain
# randomisation) rather than on the model alone. As configs/fqi_height_apex.yaml otherwise, but
# the envs whose apex states are sampled are plants drawn +-5 % off the model (plant_jitter:
# every parameter times 1 + 0.05 U(-1, 1), only plants that beat), and each sampled state's beats
# are simulated on its own plant: Q is the expected return over the family. The policy is the
# greedy action of that Q of the observation's section state (y, r, rdot, phi); it acts from the
# observation alone (no simulator, no plant parameters at run time). Retrain and export:
#   python -m agents.fqi --config configs/fqi_height_apex_family.yaml --out runs/fqi_height_apex_family
#   python -m agents.fqi --export runs/fqi_height_apex_family lce_jump_env/models/fqi_height_apex_family
# Rounds are chosen on the selection seeds 50000.. (never the benchmark's) by the mean of the
# mean apex on the nominal plant and on +-5 % plants (eval_jitters), the same seeds for both.

LCEBalloonJumpCycle-v0:
  env_kwargs: {task: height, decision: apex, task_kwargs: {w_light: 0.0, offset: 5.0}}
  plant_jitter: 0.05
  eval_jitters: [0.0, 0.05]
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
