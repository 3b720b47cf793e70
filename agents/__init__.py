"""Training, evaluation and benchmarking of controllers for the LCE balloon envs.

Scripts (each ``python -m agents.<name> --help``):

- :mod:`agents.train`: train SB3 PPO or SAC on the batched env from a YAML config;
- :mod:`agents.evaluate`: load a trained model, run fixed seeds, print metrics, save plots;
- :mod:`agents.benchmark`: compare classical chaos controllers and trained policies;
- :mod:`agents.imitate`: DAgger from the model-predictive planner or the section-map OGY into a
  PPO model (then ``agents.train --resume`` fine-tunes it);
- :mod:`agents.curriculum`: the start-state pool of a reverse curriculum
  (``agents.train --curriculum``);
- :mod:`agents.orbit_search`: periodic jumping orbits and their Floquet multipliers.

What the scripts share is in :mod:`agents.lib` (tasks, provenance, the LQR, the one-step
lookahead controller, curriculum starts, the batch-invariant MLP forward pass); every
controller and planner steps the physics through :class:`lce_jump_env.BalloonBatch` only.
Other library modules: :mod:`agents.config` (typed RL Zoo style configs), :mod:`agents.callbacks`
(chaos metrics in TensorBoard), :mod:`agents.controllers` (classical controllers, the
full-section-map OGY and the SB3 policy adapter), :mod:`agents.mpc` (model-predictive
targeting on copies of the env), :mod:`agents.features` (orbit-deviation observations),
:mod:`agents.metrics` (episode metrics and confidence intervals).
"""
