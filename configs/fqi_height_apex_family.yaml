# The shipped lce_jump_env/models/fqi_family_height_apex: fitted Q iteration (agents.fqi) on the
# height task with one decision per apex, trained over the family of plants (domain
# randomisation) rather than on the model alone. As configs/fqi_height_apex.yaml otherwise, but
# the envs whose apex states are sampled are plants drawn +-5 % off the model (plant_jitter:
# every parameter times 1 + 0.05 U(-1, 1), only plants that beat), and each sampled state's beats
# are simulated on its own plant: Q is the expected return over the family. The policy is the
# greedy action of that Q of the observation's section state (y, r, rdot, phi); it acts from the
# observation alone (no simulator, no plant parameters at run time). Retrain and export:
#   python -m agents.fqi --config configs/fqi_height_apex_family.yaml --out runs/fqi_height_apex_family
#   python -m agents.fqi --export runs/fqi_height_apex_family lce_jump_env/models/fqi_family_height_apex
# Rounds are chosen on the selection seeds 50000.. (never the benchmark's) by the mean of the
# mean apex on the nominal plant and on +-5 % plants (eval_jitters), the same 64 seeds for both:
# round 1 of 2 (5.21 nominal, 5.50 at +-5 %; the constant a = +1 on those seeds: 4.49, 4.31).
# Smaller rounds than configs/fqi_height_apex.yaml (half the envs, 3/4 of the iterations) so that
# it trains within the budget on a shared machine: 51.7 min wall on the 2 cores shared with
# other jobs (about 21 CPU minutes). The shipped run was started with rounds: 4 and stopped
# during round 2 (a round does not depend on the number of rounds: the same computation).
# A third round (python -m agents.fqi --out RUN --rounds 3 on a copy of the run) scores
# 5.30 on the selection seeds (5.36 nominal, 5.24 at +-5 %), below round 1: not shipped.

LCEBalloonJumpCycle-v0:
  env_kwargs: {task: height, decision: apex, task_kwargs: {w_light: 0.0, offset: 5.0}}
  plant_jitter: 0.05
  eval_jitters: [0.0, 0.05]
  levels: [-1.0, 1.0]
  gamma: 0.95
  rounds: 2
  iters_first: 30
  iters: 15
  epochs: 2
  batch_size: 2048
  lr: 1.0e-3
  hidden: 256
  n_random_envs: 1024
  n_policy_envs: 512
  explore_eps: 0.2
  eval_episodes: 64
  eval_seed: 50000
  seed: 0
