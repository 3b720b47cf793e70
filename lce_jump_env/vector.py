"""Deprecated: the former ``lce_jump_env.vector``, a shim over its new place (see
:data:`lce_jump_env._moved.MOVED`); it warns on import and re-exports the same objects."""

from ._moved import moved

globals().update(moved("lce_jump_env.vector"))
