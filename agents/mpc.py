"""Moved to :mod:`agents.lib.mpc` (the model-predictive planner: ``MPCController``,
``expert_for``, ``PERIODIC_TARGET``, ``PhiObserver``); this old path works for one release with
a ``DeprecationWarning``."""

from .lib.compat import moved

__getattr__ = moved(__name__, "agents.lib.mpc")
