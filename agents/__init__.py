"""Training, evaluation and benchmarking of controllers for the LCE balloon envs.

These are the repository's scripts, run from its root. The controllers they train and judge
are in the installed package: ``lce_jump_env.load_policy(name_or_folder)``
(:mod:`lce_jump_env.control`).

Scripts (each ``python -m agents.<name> --help``):

- :mod:`agents.train`: train SB3 PPO or SAC on the batched env from a YAML config;
- :mod:`agents.evaluate`: load a trained model, run fixed seeds, print metrics, save plots;
- :mod:`agents.benchmark`: compare policies and planners on 200 seeds with paired tests;
- :mod:`agents.imitate`: DAgger from the model-predictive planner or the section-map OGY into a
  PPO model (then ``agents.train --resume`` fine-tunes it);
- :mod:`agents.curriculum`: the start-state pool of a reverse curriculum
  (``agents.train --curriculum``);
- :mod:`agents.orbit_search`: periodic jumping orbits and their Floquet multipliers;
- :mod:`agents.fvi`, :mod:`agents.distill`, :mod:`agents.tune`: fitted value iteration, its
  distillation into PPO, hyperparameter and seed searches;
- :mod:`agents.policies`: print what a saved controller is (``--to-npz``).

What the scripts share is the library :mod:`agents.lib` (scripts import it, the package's
:mod:`lce_jump_env.control` and ``lce_jump_env``, never each other); every controller and
planner steps the physics through :class:`lce_jump_env.BalloonBatch` only.
"""
