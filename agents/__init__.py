"""Training, evaluation and benchmarking of controllers for the LCE balloon envs.

``agents.load_policy(path)`` loads any shipped controller (``agents/models/*``) for one env:
``gym.make(policy.env_id, **policy.env_kwargs)``, ``policy.reset(seed, env)``,
``policy.act(obs, info)``; ``policy.needs_simulator`` marks the planners.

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

What the scripts share is the library :mod:`agents.lib` (scripts import it and never each
other); every controller and planner steps the physics through
:class:`lce_jump_env.BalloonBatch` only. The modules that sat here before the library
(``agents.controllers``, ``agents.config``, ``agents.mpc``, ...) are shims that warn
(``DeprecationWarning``) for one release.
"""

__all__ = ["load_policy"]


def __getattr__(name: str):
    # ``agents.load_policy(path)``: imported on first use (it brings numba and the SB3 loader)
    if name == "load_policy":
        from .lib.policies import load_policy

        return load_policy
    raise AttributeError(f"module 'agents' has no attribute {name!r}")
