"""Training, evaluation and benchmarking of controllers for the LCE balloon envs.

Scripts (each ``python -m agents.<name> --help``):

- :mod:`agents.train`: train SB3 PPO or SAC on the batched env from a YAML config;
- :mod:`agents.evaluate`: load a trained model, run fixed seeds, print metrics, save plots;
- :mod:`agents.benchmark`: compare classical chaos controllers and trained policies.

Library modules: :mod:`agents.config` (typed RL Zoo style configs), :mod:`agents.callbacks`
(chaos metrics in TensorBoard), :mod:`agents.controllers` (classical controllers and the SB3
policy adapter), :mod:`agents.metrics` (episode metrics and confidence intervals).
"""
