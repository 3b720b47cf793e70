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

__all__ = ["load_policy"]


def __getattr__(name: str):
    # ``agents.load_policy(path)``: imported on first use (it brings numba and the SB3 loader)
    if name == "load_policy":
        from .policies import load_policy

        return load_policy
    raise AttributeError(f"module 'agents' has no attribute {name!r}")
