# The adaptive period-1 table policy (agents.adapt_table) on the apex section: the shipped
# table_period1_apex (its rows and fvi value) plus the parameter sensitivities of its rows, an
# identification table along the chaos of plants drawn +-3 % and +-5 % off the model, and a
# table of the family's period-1 orbits. At run time: the nominal light for id_beats apexes,
# the plant's parameter offsets by least squares through the identification table, its orbit
# from the orbit table, then the two-beat lookahead through the beat table corrected by
# J_theta theta and aimed at that orbit, and the section LQR of that orbit. Build and export:
#   python -m agents.adapt_table --config configs/table_adaptive_period1_apex.yaml --out runs/table_adaptive_period1_apex
#   python -m agents.adapt_table --out runs/table_adaptive_period1_apex --export lce_jump_env/models/table_adaptive_period1_apex
# The tables use the seeds 1000.. and 101000.. (plants) and the orbit seed 1; the policy's
# settings were chosen on the selection seeds 50000.. (never the benchmark's 20000..).

LCEBalloonJumpApex-v0:
  base: lce_jump_env/models/table_period1_apex
  ident_jitters: [0.05, 0.03]
  ident_envs: [256, 512]
  ident_beats: 120
  ident_seed: 1000
  orbit_samples: 6000
  orbit_range: 0.06
  orbit_seed: 1
  jitter: 0.05
  id_beats: 20
  depth: 2
  hold_q: 1.0
  refine: 0.0
  nominal_rms: 0.015
  nominal_noise: 0.0001
