"""Deprecated: the former ``lce_jump_env.analysis_cli``, a shim over its new place (see
:data:`lce_jump_env._moved.MOVED`); it warns on import and re-exports the same objects."""

from ._moved import moved

globals().update(moved("lce_jump_env.analysis_cli"))


def register(subparsers) -> None:
    """The former ``register``: every analysis subcommand and ``reproduce``."""
    from .cli import reproduce, sweeps

    sweeps.register(subparsers)
    reproduce.register(subparsers)
