# fitted value iteration (agents.fvi) toward the period-1 orbit h = 2.505 on the apex section:
# one decision per apex of a jump (LCEBalloonJumpCycle-v0 with decision='apex'), the section
# state (y, r, rdot, phi) with ydot = 0. At an apex the height is the apex record, which the
# env's sensor noise leaves exact, so under noise only (r, rdot, phi) are uncertain (at a
# maximum of r the noise on y is what costs the cycle section's table most). The reward is
# exp(-q) of the next section state, q the section LQR's scaled cost-to-go; near the orbit the
# controller may hold with the section LQR. The value is the one the table policy
# (agents.tabulate --value) looks ahead on. Retrain and export:
#   python -m agents.fvi --config configs/fvi_period1_apex.yaml --out runs/fvi_period1_apex
#   python -m agents.fvi --out runs/fvi_period1_apex --export lce_jump_env/models/fvi_period1_apex
# Rounds are chosen on the seeds 10000.. (never the benchmark's 20000..).

LCEBalloonJumpCycle-v0:
  env_kwargs: {decision: apex}
  n_candidates: 21
  gamma: 0.95
  rounds: 5
  iters_first: 30
  iters: 15
  epochs: 6
  batch_size: 2048
  lr: 1.0e-3
  hidden: 256
  n_random_envs: 256
  n_near: 8000
  n_policy_envs: 128
  explore_eps: 0.2
  p_zero: 0.3
  eval_episodes: 20
  eval_seed: 10000
  seed: 0
