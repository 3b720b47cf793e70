"""lce_jump_env: the light-driven self-jumping LCE balloon of Sun, Dai, Li & Xu (Polymers 2023).

A numba simulator of the paper's model (:func:`simulate`), its analysis, and Gymnasium
environments for controlling it; :class:`BalloonBatch` is the plant model of a batch of envs
that every controller and planner steps and copies (:func:`plant_of` gives an env's);
:func:`load_policy` loads a shipped controller by name (:func:`shipped_models`) or any saved
one from its folder (:mod:`lce_jump_env.control`).
"""

from .params import DEFAULT_STATE0, PARAM_NAMES, STATE_NAMES, BalloonParams, from_si
from .plant import BalloonBatch, plant_of
from .simulate import SimulationError, Trajectory, simulate
from .version import __version__

__all__ = [
    "BalloonBatch",
    "BalloonParams",
    "DEFAULT_STATE0",
    "PARAM_NAMES",
    "STATE_NAMES",
    "SimulationError",
    "Trajectory",
    "from_si",
    "load_policy",
    "plant_of",
    "shipped_models",
    "simulate",
    "__version__",
]


# ----------------------------------------------------------------------------------------------
# Gymnasium registrations (the env modules are imported only when an env is made)
# ----------------------------------------------------------------------------------------------
def _register_envs() -> None:
    import gymnasium

    from .envs.variants import VARIANTS

    for env_id, (kwargs, max_steps) in VARIANTS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="lce_jump_env.envs.env:LCEBalloonJumpEnv",
            vector_entry_point="lce_jump_env.envs.vector:LCEBalloonJumpVectorEnv",
            max_episode_steps=max_steps,
            kwargs=dict(kwargs),
        )


_register_envs()


def __getattr__(name: str):
    # the controllers are imported on first use (the network evaluator compiles with numba)
    if name in ("load_policy", "shipped_models", "Policy"):
        from . import control

        return getattr(control, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
