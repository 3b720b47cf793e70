# lce_jump_env/models/table_scan_period2_cycle: the shipped period-2 beat table
# (lce_jump_env/models/table_period2_cycle, its steering and its filter) with the hold-scan
# release of lce_jump_env.control.holdscan: steer until near the period-2 region, then hold a
# constant light while the returns settle, the next constant of `holds` when they do not (a
# plant off the model settles on its own period-2 orbit). Nothing is trained: the build copies
# the base table and writes these settings into its model.json (seconds; the base table's own
# training: 37.1 min with its value). Build and measure:
#   python -m agents.scan_table --config configs/table_scan_period2_cycle.yaml --out lce_jump_env/models/table_scan_period2_cycle
#   python -m agents.scan_table --measure lce_jump_env/models/table_scan_period2_cycle --jitter 0 0.02 0.05 --episodes 64
# The settings are chosen on the selection seeds 50000 .. 50063 (never the benchmark's), successes
# of 64 at nominal / +-2 % / +-5 % (the base table 63 / 21 / 6, the constant a = -0.8 26 / 27 / 19):
#   steer_beats 30, near_after 0, a hold given up near the model's orbit too: 55 / 35 / 24
#   steer_beats 60, near_tol 0, the same (no release on repeating returns):    59 / 33 / -
#   steer_beats 30, near_after 15:                                             54 / 32 / 23
#   steer_beats 60, near_after 30 (shipped):                                   59 / 30 / 22
#   hold_first true, near_after 0 / 15:                          46 / 35 / 20, 45 / 31 / 21
# The differences between the variants off the model are within the sampling error of 64 plants
# (about +-4); the shipped one keeps the table's nominal capture best.
base: lce_jump_env/models/table_period2_cycle
release_q: 10.0
settle_beats: 24
settle_tol: 0.1
near_tol: 0.3
near_after: 30
steer_beats: 60
hold_first: false
holds: [-0.8, -1.0, -0.9, -0.7, -0.6]
