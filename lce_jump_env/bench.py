"""Deprecated: the former ``lce_jump_env.bench``, a shim over its new place (see
:data:`lce_jump_env._moved.MOVED`); it warns on import and re-exports the same objects."""

from ._moved import moved

globals().update(moved("lce_jump_env.bench"))


if __name__ == "__main__":  # python -m lce_jump_env.bench (now: lce-jump bench)
    import sys

    from .cli import main

    sys.exit(main(["bench", *sys.argv[1:]]))
