"""lce_jump_env: the light-driven self-jumping LCE balloon of Sun, Dai, Li & Xu (Polymers 2023).

A numba simulator of the paper's model (:func:`simulate`), its analysis, and Gymnasium
environments for controlling it.
"""

from .params import DEFAULT_STATE0, PARAM_NAMES, STATE_NAMES, BalloonParams, from_si
from .simulate import SimulationError, Trajectory, simulate

__version__ = "0.1.0"

__all__ = [
    "BalloonParams",
    "DEFAULT_STATE0",
    "PARAM_NAMES",
    "STATE_NAMES",
    "SimulationError",
    "Trajectory",
    "from_si",
    "simulate",
    "__version__",
]
