"""Moved to :mod:`agents.lib.callbacks`; this old path works for one release with a
``DeprecationWarning``."""

from .lib.compat import moved

__getattr__ = moved(__name__, "agents.lib.callbacks")
