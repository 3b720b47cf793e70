# lce_jump_env/models/table_scan_period2_cycle: the shipped period-2 beat table
# (lce_jump_env/models/table_period2_cycle, its steering and its filter) with the hold-scan
# release of lce_jump_env.control.holdscan: steer until near the period-2 region, then hold a
# constant light while the returns settle, the next constant of `holds` when they do not (a
# plant off the model settles on its own period-2 orbit). Nothing is trained: the build copies
# the base table and writes these settings into its model.json (seconds; the base table's own
# training: 37.1 min with its value). Build and measure:
#   python -m agents.scan_table --config configs/table_scan_period2_cycle.yaml --out lce_jump_env/models/table_scan_period2_cycle
#   python -m agents.scan_table --measure lce_jump_env/models/table_scan_period2_cycle --jitter 0 0.02 0.05 --episodes 64
# The settings are chosen on the selection seeds 50000 .. 50063 (never the benchmark's).
base: lce_jump_env/models/table_period2_cycle
release_q: 10.0
settle_beats: 24
settle_tol: 0.1
near_tol: 0.3
near_after: 15
steer_beats: 30
holds: [-0.8, -1.0, -0.9, -0.7, -0.6]
