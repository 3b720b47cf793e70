# lce_jump_env/models/fvi_period2_cycle: fitted value iteration (agents.fvi) toward the stable
# period-2 orbit of the constant a = -0.8 (I = 0.47; section states found by Newton on F^2,
# lce_jump_env.control.section.periodic_orbit; apex heights 1.76 and 3.21), on the cycle variant with the
# period-2 task (which judges the rounds). The reward is exp(-q) of the next section state, q the
# least over the orbit's two states of the periodic-Lyapunov cost of the deviation, 1 at
# deviations of 1e-2 (where 99 % of the starts converge under the constant); near the orbit the
# controller holds the constant. The value is the one the table policy of period 2
# (agents.tabulate --value) looks ahead on. Retrain and export:
#   python -m agents.fvi --config configs/fvi_period2_cycle.yaml --out runs/fvi_period2_cycle
#   python -m agents.fvi --out runs/fvi_period2_cycle --export lce_jump_env/models/fvi_period2_cycle
# Rounds are chosen on the seeds 10000.. (never the benchmark's 20000..): 7 rounds, the first
# to reach 100 % of them is round 6 (29.7 min on the 2-core machine). The shipped value is
# rounds 0-6 of a rerun of this config with 10 rounds, stopped after round 6: the same
# computation (a run is deterministic: its losses equal an earlier 10-round run's to the last
# recorded digit).

LCEBalloonJumpCycle-v0:
  env_kwargs: {task_kwargs: {period: 2}}
  orbit: {period: 2, action: -0.8}
  n_candidates: 21
  gamma: 0.95
  rounds: 7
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
